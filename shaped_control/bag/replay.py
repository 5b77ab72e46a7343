"""Replay a recorded run: publish its CDR bytes again with the original timing.

Each topic gets a publisher with the recorded type and the reliability and durability
its original publishers offered. Messages go out at their log (receive) times, scaled by
``rate``; optionally ``/clock`` carries the bag time, as ``ros2 bag play --clock`` does.
"""

from __future__ import annotations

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
from shaped_control.bag.replay_cli import CLOCK_HZ_MAX, RATE_MAX, RATE_MIN
from shaped_control.core.errors import (
    BagError,
    require_non_negative,
    require_positive,
    require_range,
)
from shaped_control.wire import CLOCK, NS_PER_S

__all__ = ["ReplayOptions", "Replayer"]

#: The longest single wait of the replay loop (s): a stop is seen, no timeout overflows.
_MAX_WAIT_S = 1.0


@dataclass(frozen=True)
class ReplayOptions:
    """How to replay a bag."""

    rate: float = 1.0  # playback speed factor; 2 plays twice as fast
    loop: bool = False  # start again at the end, until stopped
    topics: tuple[str, ...] = ()  # topics to replay; empty: all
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
        if unknown := set(self.options.topics) - recorded.keys():
            raise BagError(f"topics {sorted(unknown)} are not in bag {bag.path}")
        chosen = self.options.topics or tuple(recorded)
        if self.options.clock_hz and CLOCK in chosen:
            self.get_logger().warning("publishing /clock: the recorded /clock is not replayed")
            chosen = tuple(t for t in chosen if t != CLOCK)
        self._outputs = {
            topic: self.create_publisher(
                schemas.message_class(recorded[topic].type_name),
                topic,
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

    @property
    def topics(self) -> list[str]:
        """The topics this replay publishes (not counting a generated /clock)."""
        return list(self._outputs)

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
        start_ns = self.bag.time_range_ns[0] + int(self.options.start_offset_s * NS_PER_S)
        for message in self.bag.messages(self._outputs):
            if message.log_time_ns >= start_ns:
                yield message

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
