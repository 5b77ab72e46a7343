"""The options of ``replay`` (the executable and ``shaped-control replay``), with no ROS import.

They are ``ros2 bag play``'s where the meaning is the same: ``--rate``/``-r``, ``--loop``/``-l``,
``--topics``, ``--exclude-topics``, ``--start-offset``, ``--clock [HZ]``, ``--remap``/``-m``
and ``--read-ahead-queue-size``. Building the CLI's parser needs no rclpy; the replay
itself runs in ``nodes.replay``.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Sequence

from shaped_control.core.errors import ConfigError

__all__ = [
    "CLOCK_HZ_MAX",
    "RATE_MAX",
    "RATE_MIN",
    "READ_AHEAD_DEFAULT",
    "add_arguments",
    "parse_remaps",
    "require_topic_name",
]

#: The playback speed factors replay accepts: slower than 1/100 or faster than 100 times
#: real time is not a replay any more (hours per recorded second, or a burst).
RATE_MIN, RATE_MAX = 0.01, 100.0
#: The fastest /clock replay publishes (Hz).
CLOCK_HZ_MAX = 1000.0
#: Messages read ahead of their time by default (ros2 bag play's default too).
READ_AHEAD_DEFAULT = 1000
#: An absolute ROS topic name: tokens of letters, digits and underscores, not starting
#: with a digit, separated by single slashes.
_TOPIC_NAME = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)+")


def require_topic_name(name: str, what: str) -> str:
    """``name`` if it is an absolute topic name, else ConfigError naming ``what``."""
    if not _TOPIC_NAME.fullmatch(name):
        raise ConfigError(
            f"{what} {name!r} is not a topic name: expected an absolute name such as "
            "/reference/shaped (letters, digits and '_' between single slashes)"
        )
    return name


def parse_remaps(rules: Sequence[str]) -> tuple[tuple[str, str], ...]:
    """``--remap`` rules ``OLD:=NEW`` as (old, new) pairs; ConfigError for a bad one."""
    pairs = []
    for rule in rules:
        old, separator, new = rule.partition(":=")
        if not separator:
            raise ConfigError(
                f"--remap {rule!r} is not a remapping: expected OLD:=NEW, e.g. "
                "/reference/shaped:=/replayed/reference"
            )
        pairs.append((require_topic_name(old, "--remap"), require_topic_name(new, "--remap")))
    return tuple(pairs)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the replay options to ``parser``."""
    parser.add_argument("bag", help="bag directory or .mcap file")
    parser.add_argument(
        "-r", "--rate", type=float, default=1.0,
        help=f"speed factor, {RATE_MIN:g} to {RATE_MAX:g} (default 1)",
    )  # fmt: skip
    parser.add_argument("-l", "--loop", action="store_true", help="play again at the end")
    parser.add_argument("--topics", nargs="+", default=[], help="topics to replay (default all)")
    parser.add_argument(
        "--exclude-topics", nargs="+", default=[], metavar="TOPIC",
        help="topics not to replay (of those --topics chose)",
    )  # fmt: skip
    parser.add_argument(
        "-m", "--remap", nargs="+", default=[], metavar="OLD:=NEW",
        help="publish recorded topic OLD as NEW (as ros2 bag play --remap)",
    )  # fmt: skip
    parser.add_argument(
        "--read-ahead-queue-size", type=int, default=READ_AHEAD_DEFAULT, metavar="N",
        help="messages read from the bag ahead of their time, by a thread of their own, so "
        f"that reading never delays a message (default {READ_AHEAD_DEFAULT})",
    )  # fmt: skip
    parser.add_argument(
        "--start-offset",
        type=float,
        default=0.0,
        metavar="S",
        help="skip S seconds of bag time (less than the bag's length)",
    )
    parser.add_argument(
        "--clock", type=float, nargs="?", const=100.0, default=0.0, metavar="HZ",
        help=f"publish /clock with the bag time at HZ, up to {CLOCK_HZ_MAX:g} "
        "(default 100 when given), best effort with depth 1 as ros2 bag play --clock",
    )  # fmt: skip
    parser.add_argument(
        "--wait-for-subscribers", type=float, default=0.0, metavar="S",
        help="wait up to S seconds for every topic to have a subscriber",
    )  # fmt: skip
