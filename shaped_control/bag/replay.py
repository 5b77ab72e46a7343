"""Replay a recorded run, without ROS: which topics, under which names, each due when.

``Playback`` checks the options against the bag, reads it up to ``read_ahead_queue_size``
messages ahead in a thread of its own (so that reading and decompressing a chunk never
delays a message) and hands each message on at its log (receive) time, scaled by
``rate``; with ``clock_hz`` it hands on the bag time at that rate too, as
``ros2 bag play --clock`` does. What it hands on to is given: ``nodes.replay`` publishes.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from shaped_control.bag.reader import BagReader, RawMessage, TopicInfo
from shaped_control.bag.replay_options import (
    CLOCK_HZ_MAX,
    RATE_MAX,
    RATE_MIN,
    READ_AHEAD_DEFAULT,
    require_topic_name,
)
from shaped_control.core.errors import (
    BagError,
    ConfigError,
    require_non_negative,
    require_positive,
    require_range,
)
from shaped_control.wire import CLOCK, NS_PER_S

__all__ = ["ClockTicker", "Playback", "ReplayOptions"]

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


class ClockTicker:
    """Hands on the bag time at a fixed wall-clock period (``publish`` sends it)."""

    def __init__(self, publish: Callable[[int], None], period_s: float) -> None:
        self.publish = publish
        self.period_s = period_s
        self.next_s = 0.0  # the wall time (monotonic) of the next tick

    def tick(self, now_s: float, bag_time_ns: int) -> None:
        """Publish ``bag_time_ns`` if the tick is due at ``now_s``."""
        if now_s >= self.next_s:
            self.publish(bag_time_ns)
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


def _published_names(options: ReplayOptions, chosen: tuple[str, ...]) -> dict[str, str]:
    """The name each chosen topic is published as: its own, or its ``remap`` target."""
    remap = dict(options.remap)
    for old, new in remap.items():
        if old not in chosen:
            raise BagError(
                f"--remap {old}:={new}: {old} is not among the replayed topics {list(chosen)}"
            )
    if clash := sorted((set(chosen) - remap.keys()) & set(remap.values())):
        raise BagError(f"--remap publishes onto {clash[0]}, which is replayed too")
    return {topic: remap.get(topic, topic) for topic in chosen}


class Playback:
    """The messages of a bag to replay, each handed on at its time; call :meth:`run`.

    ``stop``: an event that ends ``run`` when set (e.g. by a signal handler). Raises
    BagError for options the bag cannot meet (a topic it lacks, a start past its end).
    """

    def __init__(
        self, bag: BagReader, options: ReplayOptions, stop: threading.Event | None = None
    ) -> None:
        _require_start_in(bag, options.start_offset_s)
        self.bag = bag
        self.options = options
        recorded = bag.topics()
        given = {*options.topics, *options.exclude_topics}
        if unknown := given - recorded.keys():
            raise BagError(f"topics {sorted(unknown)} are not in bag {bag.path}")
        chosen = tuple(t for t in options.topics or recorded if t not in options.exclude_topics)
        #: Whether a recorded /clock is left out because the bag time is published instead.
        self.skips_recorded_clock = bool(options.clock_hz) and CLOCK in chosen
        if self.skips_recorded_clock:
            chosen = tuple(t for t in chosen if t != CLOCK)
        #: Each replayed topic and the name it is published as (another if remapped).
        self.names = _published_names(options, chosen)
        #: Each replayed topic as recorded (type, offered QoS, ...).
        self.recorded: dict[str, TopicInfo] = {topic: recorded[topic] for topic in chosen}
        self.stop_event = stop if stop is not None else threading.Event()

    def stop(self) -> None:
        """Make :meth:`run` return soon; safe from a signal handler or another thread."""
        self.stop_event.set()

    def run(
        self, publish: Callable[[str, bytes], None], ticker: ClockTicker | None = None
    ) -> dict[str, int]:
        """Hand each message to ``publish`` at its time (again and again with ``loop``).

        ``ticker`` gets the bag time while messages wait. Returns the counts per topic.
        """
        counts = dict.fromkeys(self.names, 0)
        while not self.stop_event.is_set():
            for message in self._timed(self._messages(), ticker):
                publish(message.topic, message.data)
                counts[message.topic] += 1
            if not self.options.loop:
                break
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
            for message in self.bag.messages(self.names):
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

    def _timed(
        self, messages: Iterator[RawMessage], ticker: ClockTicker | None
    ) -> Iterator[RawMessage]:
        """Yield each message at its scaled log time, ticking the bag time while waiting."""
        origin_ns: int | None = None
        wall_start = time.monotonic()
        rate, stop = self.options.rate, self.stop_event
        for message in messages:
            if origin_ns is None:
                origin_ns = message.log_time_ns
            due = wall_start + (message.log_time_ns - origin_ns) / NS_PER_S / rate
            while not stop.is_set():
                now = time.monotonic()
                if ticker is not None:
                    bag_now = origin_ns + int((now - wall_start) * rate * NS_PER_S)
                    ticker.tick(now, min(bag_now, message.log_time_ns))
                if now >= due:
                    break
                wake = due if ticker is None else min(due, ticker.next_s)
                stop.wait(min(max(wake - now, 0.0), _MAX_WAIT_S))
            if stop.is_set():
                return
            yield message
