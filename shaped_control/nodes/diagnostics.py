"""Diagnostics of the loop nodes: drop counters, loop rate, status messages."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node
from rclpy.publisher import Publisher

from shaped_control.core.freshness import StampVerdict
from shaped_control.nodes.messages import MessageFault, set_stamp

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
HARDWARE_ID = "shaped_control"


#: At most one "dropped a message" warning per node this often (s).
DROP_LOG_PERIOD_S = 1.0

#: Why a message was dropped: a fault of its content, or a refusing verdict on its stamp.
DropReason = MessageFault | StampVerdict
#: Every drop reason, in the order the diagnostics list them.
DROP_REASONS: tuple[DropReason, ...] = (
    *MessageFault,
    *(verdict for verdict in StampVerdict if not verdict.accepted),
)


class DropCounter:
    """How many incoming messages were dropped, per topic and reason; warns on the node's log.

    The warning is throttled here, not by the logger: rclpy's own throttling inspects the
    caller's frame on every call (about 0.4 ms), which a flood of bad messages would turn
    into most of a core.
    """

    def __init__(self, logger: RcutilsLogger) -> None:
        self.counts: dict[tuple[str, DropReason], int] = {}
        self._logger = logger
        self._warned = -math.inf  # monotonic time of the last warning
        self._reported = 0  # the total at the last status

    def drop(self, topic: str, reason: DropReason) -> int:
        """Count one drop and warn (throttled); return the count for this topic and reason."""
        key = (topic, reason)
        count = self.counts[key] = self.counts.get(key, 0) + 1
        now = time.monotonic()
        if now - self._warned >= DROP_LOG_PERIOD_S:
            self._warned = now
            self._logger.warn(f"dropped a {reason.value} message on {topic} ({count} so far)")
        return count

    def new_since_status(self) -> int:
        """Drops since the last call: a status warns of a window's drops, not of old ones."""
        total = sum(self.counts.values())
        new, self._reported = total - self._reported, total
        return new

    def by_reason(self) -> dict[str, int]:
        """Drops per reason, summed over topics, every reason present (0 if none)."""
        totals = {f"dropped_{reason.value}": 0 for reason in DROP_REASONS}
        for (_, reason), count in self.counts.items():
            totals[f"dropped_{reason.value}"] += count
        return totals

    def by_topic(self) -> dict[str, int]:
        """Drops per topic and reason, as ``dropped_<reason> <topic>`` (only those seen)."""
        return {
            f"dropped_{reason.value} {topic}": count
            for (topic, reason), count in sorted(self.counts.items(), key=_by_topic_and_name)
        }


def _by_topic_and_name(item: tuple[tuple[str, DropReason], int]) -> tuple[str, str]:
    """Sort key of a drop count: its topic, then its reason's name."""
    (topic, reason), _ = item
    return topic, reason.name


class RateMeter:
    """Cycles per wall-clock second since the last reading."""

    def __init__(self) -> None:
        self._count = 0
        self._since = time.monotonic()

    def tick(self) -> None:
        """Count one cycle."""
        self._count += 1

    def read_hz(self) -> float:
        """The rate (1/s) over the window that ends now; starts a new window."""
        now = time.monotonic()
        elapsed = now - self._since
        rate = self._count / elapsed if elapsed > 0.0 else 0.0
        self._count, self._since = 0, now
        return rate


def status(
    node_name: str, level: bytes, message: str, values: Mapping[str, object]
) -> DiagnosticStatus:
    """One ``DiagnosticStatus`` named ``<node>: status`` with the given key-values."""
    return DiagnosticStatus(
        level=level,
        name=f"{node_name}: status",
        message=message,
        hardware_id=HARDWARE_ID,
        values=[KeyValue(key=key, value=_text(value)) for key, value in values.items()],
    )


def diagnostic_array(stamp: Time, *statuses: DiagnosticStatus) -> DiagnosticArray:
    """A ``DiagnosticArray`` stamped ``stamp``."""
    array = DiagnosticArray(status=list(statuses))
    array.header.stamp = stamp
    return array


def publish(
    node: Node,
    publisher: Publisher,
    level: bytes,
    message: str,
    values: Mapping[str, object],
    *,
    stamp_ns: int | None = None,
) -> None:
    """Publish ``node``'s status as a one-status array.

    Stamped ``stamp_ns`` (a lockstep node's sim time: the step it handled last), or with
    the node's clock when None (realtime).
    """
    if stamp_ns is None:
        stamp = node.get_clock().now().to_msg()
    else:
        stamp = Time()
        set_stamp(stamp, max(stamp_ns, 0))
    publisher.publish(diagnostic_array(stamp, status(node.get_name(), level, message, values)))


def _text(value: object) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)
