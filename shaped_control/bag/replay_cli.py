"""The ``replay`` executable: ``replay BAG [--rate R] [--loop] [--topics T ...] [--clock HZ]``.

``add_arguments`` and ``run`` let ``shaped-control replay`` offer the same command; rclpy is
imported only when a replay runs, so building the CLI's parser needs no ROS.
"""

from __future__ import annotations

import argparse
import signal
import sys
from types import FrameType

from shaped_control.bag.reader import open_bag
from shaped_control.core.errors import ShapedControlError

__all__ = ["add_arguments", "main", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the replay options to ``parser``."""
    parser.add_argument("bag", help="bag directory or .mcap file")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1)")
    parser.add_argument("--loop", action="store_true", help="play again at the end")
    parser.add_argument("--topics", nargs="+", default=[], help="topics to replay (default all)")
    parser.add_argument(
        "--start-offset", type=float, default=0.0, metavar="S", help="skip S seconds of bag time"
    )
    parser.add_argument(
        "--clock", type=float, nargs="?", const=100.0, default=0.0, metavar="HZ",
        help="publish /clock with the bag time at HZ (default 100 when given)",
    )  # fmt: skip
    parser.add_argument(
        "--wait-for-subscribers", type=float, default=0.0, metavar="S",
        help="wait up to S seconds for every topic to have a subscriber",
    )  # fmt: skip


def run(args: argparse.Namespace, ros_args: list[str] | None = None) -> int:
    """Replay as ``args`` say; print the counts. Returns the exit status."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from shaped_control.bag.replay import Replayer, ReplayOptions

    options = ReplayOptions(
        rate=args.rate,
        loop=args.loop,
        topics=tuple(args.topics),
        start_offset_s=args.start_offset,
        clock_hz=args.clock,
        wait_for_subscribers_s=args.wait_for_subscribers,
    )
    bag = open_bag(args.bag)
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        replayer = Replayer(bag, options)

        def on_signal(signum: int, frame: FrameType | None) -> None:
            replayer.stop()

        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
        counts = replayer.play()
        replayer.destroy_node()
    finally:
        rclpy.try_shutdown()
    per_topic = ", ".join(f"{t}={n}" for t, n in sorted(counts.items()))
    print(f"replayed {sum(counts.values())} messages: {per_topic}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``replay`` executable; ROS arguments follow ``--ros-args``."""
    from rclpy.utilities import remove_ros_args

    full = sys.argv if argv is None else ["replay", *argv]
    parser = argparse.ArgumentParser(prog="replay", description="Replay a recorded run.")
    add_arguments(parser)
    args = parser.parse_args(remove_ros_args(full)[1:])
    try:
        return run(args, full)
    except ShapedControlError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
