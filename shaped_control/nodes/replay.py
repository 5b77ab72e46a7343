"""The ``replay`` executable: ``replay BAG [--rate R] [--loop] [--topics T ...] [--clock HZ]``.

Publishes a bag's topics again, raw CDR bytes unchanged, with their recorded timing scaled
by ``--rate`` (see ``bag.replay``). The options are ``ros2 bag play``'s where they mean the
same: also ``--exclude-topics``, ``--start-offset``, ``--remap OLD:=NEW`` and
``--read-ahead-queue-size``. ROS arguments follow ``--ros-args``. SIGINT or SIGTERM ends
the replay; the counts are printed either way.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence

from shaped_control.bag.reader import BagReader, TruncatedBagWarning, open_bag
from shaped_control.bag.replay import Replayer, ReplayOptions
from shaped_control.config import RosArguments
from shaped_control.nodes.replay_options import add_arguments, parse_remaps
from shaped_control.nodes.spin import RosProcess, ros_process, run_executable, stop_on_signals
from shaped_control.nodes.usage import Topic, Usage, make_parser

__all__ = ["main", "play", "run"]

USAGE = Usage(
    prog="replay",
    doc=__doc__ or "",
    publishes=(Topic("(recorded)", "as recorded", "the bag's topics, or those of --topics"),),
)


def _open(path: str) -> BagReader:
    """Open the bag; a file that was never finished is said in one line, ``warning: ...``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TruncatedBagWarning)
        bag = open_bag(path)
    for warning in caught:
        print(f"warning: {warning.message}", file=sys.stderr)
    return bag


def _options(args: argparse.Namespace) -> ReplayOptions:
    """The replay options of the command line, validated."""
    return ReplayOptions(
        rate=args.rate,
        loop=args.loop,
        topics=tuple(args.topics),
        exclude_topics=tuple(args.exclude_topics),
        remap=parse_remaps(args.remap),
        read_ahead_queue_size=args.read_ahead_queue_size,
        start_offset_s=args.start_offset,
        clock_hz=args.clock,
        wait_for_subscribers_s=args.wait_for_subscribers,
    )


def play(process: RosProcess, bag: BagReader, options: ReplayOptions) -> int:
    """Replay ``bag`` on ``process``; print the counts per topic."""
    replayer = process.add(Replayer(bag, options, context=process.context, stop=process.stop))
    counts = replayer.play()
    names = {t: t if t == p else f"{t} (as {p})" for t, p in replayer.published.items()}
    per_topic = ", ".join(f"{names[t]}={n}" for t, n in sorted(counts.items()))
    print(f"replayed {sum(counts.values())} messages: {per_topic}")
    return 0


def run(args: argparse.Namespace) -> int:
    """``shaped-control replay``: the same replay, its options already parsed.

    The options and the bag are checked before ROS starts.
    """
    options, bag = _options(args), _open(args.bag)
    with ros_process(["replay"], stop_on_signals()) as process:
        return play(process, bag, options)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``replay`` executable."""
    parser = make_parser(USAGE)
    add_arguments(parser)

    def replay(process: RosProcess, args: argparse.Namespace, _: RosArguments) -> int:
        return play(process, _open(args.bag), _options(args))

    return run_executable(None if argv is None else ["replay", *argv], USAGE, replay, parser)


if __name__ == "__main__":
    sys.exit(main())
