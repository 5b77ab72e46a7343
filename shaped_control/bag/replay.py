"""Replay a recorded run: publish its CDR bytes again with the original timing.

Each topic gets a publisher with the recorded type and the reliability and durability
its original publishers offered (under a new name if remapped). Messages go out at their
log (receive) times, scaled by ``rate``; optionally ``/clock`` carries the bag time, as
``ros2 bag play --clock`` does. A thread reads the bag up to ``read_ahead_queue_size``
messages ahead, so that reading and decompressing a chunk never delays a message.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from shaped_control.bag import schemas
from shaped_control.bag.qos import subscription_qos
from shaped_control.bag.reader import BagReader, RawMessage
from shaped_control.core.errors import (
    BagError,
    ConfigError,
    require_non_negative,
    require_positive,
    require_range,
)
from shaped_control.nodes.replay_options import (
    CLOCK_HZ_MAX,
    RATE_MAX,
    RATE_MIN,
    READ_AHEAD_DEFAULT,
    require_topic_name,
)
from shaped_control.wire import CLOCK, NS_PER_S

__all__ = ["ReplayOptions", "Replayer"]

#: The longest single wait of the replay loop (s): a stop is seen, no timeout overflows.
_MAX_WAIT_S = 1.0
#: What the read-ahead thread puts last in its queue: the bag is read to its end.
_END = object()


@dataclass(frozen=True)
class ReplayOptions:
    """How to replay a bag."""

    rate: float = 1.0  # playback speed factor; 2 plays twice as fast
    loop: bool = False  # start again at the end, until stopped
    topics: tuple[str, ...] = ()  # topics to replay; empty: all
    exclude_topics: tuple[str, ...] = ()  # topics not to replay
    remap: tuple[tuple[str, str], ...] = ()  # (recorded topic, name to publish it as)
    read_ahead_queue_size: int = READ_AHEAD_DEFAULT  # messages read ahead of their time
    start_offset_s: float = 0.0  # skip this much bag time at the start, s
    clock_hz: float = 0.0  # publish /clock (bag time) at this rate, Hz; 0: off
    wait_for_subscribers_s: float = 0.0  # wait up to this long for every topic to have one, s
    queue_depth: int = 1000  # publisher history depth

    def __post_init__(self) -> None:
        """Validate the options."""
        require_range("rate", self.rate, RATE_MIN, RATE_MAX, context="replay")
        require_non_negative("start_offset_s", self.start_offset_s, "replay")
        require_range("clock_hz", self.clock_hz, 0.0, CLOCK_HZ_MAX, context="replay")
        require_non_negative("wait_for_subscribers_s", self.wait_for_subscribers_s, "replay")
        require_positive("queue_depth", self.queue_depth, "replay")
        size = self.read_ahead_queue_size
        if isinstance(size, bool) or not isinstance(size, int):
            raise ConfigError(f"read_ahead_queue_size={size!r} is not an integer")
        require_positive("read_ahead_queue_size", size, "replay")
        for name in (*self.topics, *self.exclude_topics):
            require_topic_name(name, "topic")
        targets = [new for _, new in self.remap]
        if doubles := sorted({t for t in targets if targets.count(t) > 1}):
            raise ConfigError(f"--remap gives several topics the name {doubles[0]}")


@dataclass
class _Clock:
    """Publishes the bag time at a fixed wall-clock period."""

    publisher: Any
    period_s: float
    next_s: float = field(default=0.0)

    def tick(self, now_s: float, bag_time_ns: int) -> None:
        if now_s >= self.next_s:
            sec, nanosec = divmod(bag_time_ns, NS_PER_S)
            message = Clock()
            message.clock.sec, message.clock.nanosec = sec, nanosec
            self.publisher.publish(message)
            self.next_s = max(self.next_s + self.period_s, now_s)


def _require_start_in(bag: BagReader, start_offset_s: float) -> None:
    """Refuse a start offset at or past the end of the bag: nothing would be replayed."""
    start_ns, end_ns = bag.time_range_ns
    length_s = (end_ns - start_ns) / NS_PER_S
    if start_offset_s and start_offset_s >= length_s:
        raise BagError(
            f"start_offset_s={start_offset_s:g} is past the end of bag {bag.path}: "
            f"expected less than its length, {length_s:.3f} s"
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
        options = options or ReplayOptions()
        _require_start_in(bag, options.start_offset_s)
        super().__init__(node_name, **node_options)
        self.bag = bag
        self.options = options
        recorded = bag.topics()
        given = {*self.options.topics, *self.options.exclude_topics}
        if unknown := given - recorded.keys():
            raise BagError(f"topics {sorted(unknown)} are not in bag {bag.path}")
        chosen = tuple(
            t for t in self.options.topics or recorded if t not in self.options.exclude_topics
        )
        if self.options.clock_hz and CLOCK in chosen:
            self.get_logger().warning("publishing /clock: the recorded /clock is not replayed")
            chosen = tuple(t for t in chosen if t != CLOCK)
        names = self._published_names(chosen)
        self._outputs = {
            topic: self.create_publisher(
                schemas.message_class(recorded[topic].type_name),
                names[topic],
                subscription_qos(recorded[topic].offered_qos, self.options.queue_depth),
            )
            for topic in chosen
        }
        self._ticker = (
            _Clock(self.create_publisher(Clock, CLOCK, 10), 1.0 / self.options.clock_hz)
            if self.options.clock_hz
            else None
        )
        self._stop = stop if stop is not None else threading.Event()

    def _published_names(self, chosen: tuple[str, ...]) -> dict[str, str]:
        """The name each chosen topic is published as: its own, or its ``remap`` target."""
        remap = dict(self.options.remap)
        for old, new in remap.items():
            if old not in chosen:
                raise BagError(
                    f"--remap {old}:={new}: {old} is not among the replayed topics {list(chosen)}"
                )
        if clash := sorted((set(chosen) - remap.keys()) & set(remap.values())):
            raise BagError(f"--remap publishes onto {clash[0]}, which is replayed too")
        return {topic: remap.get(topic, topic) for topic in chosen}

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
        self._stop.set()

    def play(self) -> dict[str, int]:
        """Publish the bag (again and again with ``loop``) and return the counts per topic."""
        counts = dict.fromkeys(self._outputs, 0)
        self._wait_for_subscribers()
        while not self._stop.is_set():
            for message in self._timed(self._messages()):
                self._outputs[message.topic].publish(message.data)
                counts[message.topic] += 1
            if not self.options.loop:
                break
        for publisher in self._outputs.values():
            publisher.wait_for_all_acked(Duration(seconds=2))
        return counts

    def _messages(self) -> Iterator[RawMessage]:
        """The bag's messages from the start offset on, read ahead by a thread of their own.

        The thread stops when the queue is drained or the replay stops; an error it meets
        (a damaged file) is raised here, in order, after the messages before it.
        """
        ahead: queue.Queue[Any] = queue.Queue(maxsize=self.options.read_ahead_queue_size)
        done = threading.Event()
        reader = threading.Thread(target=self._read_ahead, args=(ahead, done), daemon=True)
        reader.start()
        try:
            while True:
                item = ahead.get()
                if item is _END:
                    return
                if isinstance(item, BaseException):
                    raise item
                yield item
        finally:
            done.set()
            reader.join()

    def _read_ahead(self, ahead: queue.Queue[Any], done: threading.Event) -> None:
        """Fill ``ahead`` with the messages to play, then _END (or the error met)."""
        start_ns = self.bag.time_range_ns[0] + int(self.options.start_offset_s * NS_PER_S)
        item: Any = _END
        try:
            for message in self.bag.messages(self._outputs):
                if message.log_time_ns >= start_ns and not self._put(ahead, message, done):
                    return
        except Exception as error:  # a damaged file, or any other failure: the player raises it
            item = error
        self._put(ahead, item, done)

    def _put(self, ahead: queue.Queue[Any], item: object, done: threading.Event) -> bool:
        """Put ``item`` once there is room; False if the player went away first."""
        while not done.is_set():
            try:
                ahead.put(item, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def _timed(self, messages: Iterator[RawMessage]) -> Iterator[RawMessage]:
        """Yield each message at its scaled log time, ticking /clock while waiting."""
        origin_ns: int | None = None
        wall_start = time.monotonic()
        for message in messages:
            if origin_ns is None:
                origin_ns = message.log_time_ns
            due = wall_start + (message.log_time_ns - origin_ns) / NS_PER_S / self.options.rate
            while not self._stop.is_set():
                now = time.monotonic()
                if self._ticker is not None:
                    bag_now = origin_ns + int((now - wall_start) * self.options.rate * NS_PER_S)
                    self._ticker.tick(now, min(bag_now, message.log_time_ns))
                if now >= due:
                    break
                wake = due if self._ticker is None else min(due, self._ticker.next_s)
                self._stop.wait(min(max(wake - now, 0.0), _MAX_WAIT_S))
            if self._stop.is_set():
                return
            yield message

    def _wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + self.options.wait_for_subscribers_s
        while time.monotonic() < deadline and not self._stop.is_set():
            if all(p.get_subscription_count() > 0 for p in self._outputs.values()):
                return
            self._stop.wait(0.01)
