"""The ``replay`` executable: ``replay BAG [--rate R] [--loop] [--topics T ...] [--clock HZ]``.

Publishes a bag's topics again, raw CDR bytes unchanged, with their recorded timing scaled
by ``--rate`` (``bag.replay`` says what is due when; the ``Replayer`` node publishes it).
Each topic gets a publisher with the recorded type and the reliability and durability
its original publishers offered (under a new name if remapped); optionally ``/clock``
carries the bag time. The options are ``ros2 bag play``'s where they mean the same: also
``--exclude-topics``, ``--start-offset``, ``--remap OLD:=NEW`` and
``--read-ahead-queue-size``. ROS arguments follow ``--ros-args``. SIGINT or SIGTERM ends
the replay; the counts are printed either way.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
import warnings
from collections.abc import Sequence
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from shaped_control.bag import schemas
from shaped_control.bag.reader import BagReader, TruncatedBagWarning, open_bag
from shaped_control.bag.replay import ClockTicker, Playback, ReplayOptions
from shaped_control.bag.replay_options import add_arguments, parse_remaps
from shaped_control.config import RosArguments
from shaped_control.nodes.qos import CLOCK_QOS, replay_qos
from shaped_control.nodes.spin import RosProcess, ros_process, run_executable, stop_on_signals
from shaped_control.nodes.usage import Topic, Usage, make_parser
from shaped_control.wire import CLOCK, NS_PER_S

__all__ = ["Replayer", "main", "play", "run"]

USAGE = Usage(
    prog="replay",
    doc=__doc__ or "",
    publishes=(Topic("(recorded)", "as recorded", "the bag's topics, or those of --topics"),),
)


class Replayer(Node):
    """A node that republishes a bag's raw messages; call :meth:`play`."""

    def __init__(
        self,
        bag: BagReader,
        options: ReplayOptions | None = None,
        node_name: str = "replay",
        *,
        stop: threading.Event | None = None,
        **node_options: Any,
    ) -> None:
        """``stop``: an event that ends ``play`` when set (e.g. by a signal handler)."""
        self.playback = Playback(bag, options or ReplayOptions(), stop)
        super().__init__(node_name, **node_options)
        self.bag = bag
        self.options = self.playback.options
        if self.playback.skips_recorded_clock:
            self.get_logger().warning("publishing /clock: the recorded /clock is not replayed")
        self._outputs = {
            topic: self.create_publisher(
                schemas.message_class(info.type_name),
                self.playback.names[topic],
                replay_qos(info.offered_qos, self.options.queue_depth),
            )
            for topic, info in self.playback.recorded.items()
        }
        self._ticker: ClockTicker | None = None
        if self.options.clock_hz:
            self._clock_pub = self.create_publisher(Clock, CLOCK, CLOCK_QOS)
            self._ticker = ClockTicker(self._publish_clock, 1.0 / self.options.clock_hz)

    @property
    def topics(self) -> list[str]:
        """The recorded topics this replay publishes (not counting a generated /clock)."""
        return list(self._outputs)

    @property
    def published(self) -> dict[str, str]:
        """Each replayed topic and the name it is published as (another if remapped)."""
        return {topic: publisher.topic_name for topic, publisher in self._outputs.items()}

    def stop(self) -> None:
        """Make :meth:`play` return soon; safe from a signal handler or another thread."""
        self.playback.stop()

    def play(self) -> dict[str, int]:
        """Publish the bag (again and again with ``loop``) and return the counts per topic."""
        self._wait_for_subscribers()
        counts = self.playback.run(self._publish, self._ticker)
        for publisher in self._outputs.values():
            publisher.wait_for_all_acked(Duration(seconds=2))
        return counts

    def _publish(self, topic: str, data: bytes) -> None:
        self._outputs[topic].publish(data)

    def _publish_clock(self, time_ns: int) -> None:
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(time_ns, NS_PER_S)
        self._clock_pub.publish(message)

    def _wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + self.options.wait_for_subscribers_s
        stop = self.playback.stop_event
        while time.monotonic() < deadline and not stop.is_set():
            if all(p.get_subscription_count() > 0 for p in self._outputs.values()):
                return
            stop.wait(0.01)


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
