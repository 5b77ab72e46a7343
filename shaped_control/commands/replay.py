"""`shaped-control replay`: publish a bag's topics again, with their timing and bytes.

The options are the replay executable's (``bag.replay_options``); the replay itself
runs in ``nodes.replay``, which needs rclpy, so it is imported only when it runs.
"""

from __future__ import annotations

import argparse

from shaped_control.bag.replay_options import add_arguments

__all__ = ["DESCRIPTION", "add_arguments", "run"]

DESCRIPTION = (
    "Publish the recorded topics again, raw CDR bytes unchanged, with their recorded "
    "timing scaled by --rate. Nodes in realtime mode can consume it: e.g. replay only "
    "/reference/shaped to drive a new controller and plant against the same reference."
)


def run(args: argparse.Namespace) -> int:
    """Replay the bag of ``args`` over ROS 2."""
    from shaped_control.nodes import replay  # noqa: PLC0415 (rclpy: only a replay loads it)

    return int(replay.run(args))
