"""`shaped-control reindex`: finish a killed recording's files, as ``ros2 bag reindex`` does."""

from __future__ import annotations

import argparse
from pathlib import Path

from shaped_control.bag.reindex import reindex

__all__ = ["DESCRIPTION", "add_arguments", "run"]

DESCRIPTION = (
    "Rewrite each unfinished MCAP file of the bag (a recorder killed by SIGKILL) from "
    "its complete chunks into a finished one, and write metadata.yaml, so that rosbags, "
    "the mcap CLI and rosbag2 open the bag. Finished files are left alone."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the reindex options to ``parser``."""
    parser.add_argument("bag", type=Path, help="the bag directory")


def run(args: argparse.Namespace) -> int:
    """Reindex the bag of ``args`` and print one line."""
    print(reindex(args.bag).summary())
    return 0
