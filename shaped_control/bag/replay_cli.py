"""The options of ``replay`` (the executable and ``shaped-control replay``), with no ROS import.

Building the CLI's parser needs no rclpy; the replay itself runs in ``nodes.replay``.
"""

from __future__ import annotations

import argparse

__all__ = ["CLOCK_HZ_MAX", "RATE_MAX", "RATE_MIN", "add_arguments"]

#: The playback speed factors replay accepts: slower than 1/100 or faster than 100 times
#: real time is not a replay any more (hours per recorded second, or a burst).
RATE_MIN, RATE_MAX = 0.01, 100.0
#: The fastest /clock replay publishes (Hz).
CLOCK_HZ_MAX = 1000.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the replay options to ``parser``."""
    parser.add_argument("bag", help="bag directory or .mcap file")
    parser.add_argument(
        "--rate", type=float, default=1.0,
        help=f"speed factor, {RATE_MIN:g} to {RATE_MAX:g} (default 1)",
    )  # fmt: skip
    parser.add_argument("--loop", action="store_true", help="play again at the end")
    parser.add_argument("--topics", nargs="+", default=[], help="topics to replay (default all)")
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
        "(default 100 when given)",
    )  # fmt: skip
    parser.add_argument(
        "--wait-for-subscribers", type=float, default=0.0, metavar="S",
        help="wait up to S seconds for every topic to have a subscriber",
    )  # fmt: skip
