"""The ``recorder`` node: record topics of the graph to a rosbag2 MCAP bag, bytes as they are.

Subscriptions are raw (the CDR bytes with their encapsulation header, never
re-serialised) with one-argument callbacks, which work on the EventsExecutor. The graph's
topics are subscribed at start-up with the QoS the graph offers, so that a run is
recorded from its first message; other topics are discovered periodically, each
subscription's reliability and durability matching its publishers'. Reliable topics keep
every message; losses that DDS reports are counted, logged and stored in the bag. A full
disk stops the recording, never the process, and the bag is finished with what it held.
The bag is finished on ``close()``, on SIGINT and on SIGTERM.

Run as its own process, the recorder also asks the loop nodes for their parameters
through their standard parameter services (what ``ros2 param dump`` does) and stores them
as the run information that the composed graph writes, so that the bag says its time
model and actuator limit; nodes that never answer are named there, never guessed.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from collections.abc import Callable, Collection
from contextlib import suppress
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.client import Client
from rclpy.event_handler import QoSSubscriptionEventType
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription
from rclpy.task import Future
from rclpy.topic_endpoint_info import TopicEndpointInfo

from shaped_control import __version__, wire
from shaped_control.bag import schemas
from shaped_control.bag.analysis import run_info_record
from shaped_control.bag.cdr import leading_stamp_ns
from shaped_control.bag.rosbag2 import OfferedQos
from shaped_control.bag.writer import BagWriteError, BagWriter, fresh_directory
from shaped_control.config import RosArguments
from shaped_control.core.errors import (
    BagError,
    ConfigError,
    require_choice,
    require_non_negative,
    require_positive,
)
from shaped_control.core.parameters import NODES, RECORDER_PARAMETERS, node_parameters
from shaped_control.nodes.params import refuse_undeclared, values_as_overrides
from shaped_control.nodes.qos import TOPIC_QOS, recording_qos
from shaped_control.nodes.spin import RosProcess, run_executable
from shaped_control.nodes.usage import Topic, Usage, graph_parameter_names

__all__ = ["Recorder", "RecorderSettings", "main"]

RECORDER_INFO = wire.RECORDER_INFO
#: Topics of the ROS infrastructure that "record everything" leaves out.
INFRASTRUCTURE_TOPICS = frozenset({"/rosout", "/parameter_events"})
#: Smallest split size (MB) and duration (s) but 0: smaller ones make thousands of files.
MIN_SPLIT_MB = 1.0
#: After a stop request: spin until no message came for DRAIN_QUIET_S (s), at most
#: DRAIN_LIMIT_S, so that what DDS already delivered (and acknowledged) reaches the bag.
DRAIN_QUIET_S = 0.2
DRAIN_LIMIT_S = 3.0
MIN_SPLIT_S = 1.0
#: A parameter request unanswered this long is sent again: a response can be lost while
#: the service's endpoints are still matching, or the node may have been restarted.
REQUEST_TIMEOUT_S = 2.0
#: A /clock at or past this (ns, about 11.6 days) is a wall clock, not lockstep sim time.
WALL_CLOCK_NS = 10**6 * wire.NS_PER_S


@dataclass(frozen=True)
class RecorderSettings:
    """The recorder's parameters, validated."""

    topics: tuple[str, ...]
    topic_regex: str
    output_dir: Path
    run_name: str
    compression: str
    split_size_mb: float
    split_duration_s: float
    queue_depth: int
    discovery_period_s: float
    flush_period_s: float

    @property
    def bag_dir(self) -> Path:
        """The bag directory: ``output_dir/run_name``."""
        return self.output_dir / self.run_name

    def wants(self, topic: str) -> bool:
        """True if ``topic`` is to be recorded (everything but infrastructure if none given)."""
        if not self.topics and not self.topic_regex:
            return topic not in INFRASTRUCTURE_TOPICS
        return topic in self.topics or bool(
            self.topic_regex and re.fullmatch(self.topic_regex, topic)
        )


def _descriptor(description: str) -> ParameterDescriptor:
    # Read-only: the bag is opened at start-up. Dynamic typing: any value is read, and
    # _typed refuses a wrong type in one line (rclpy would raise at the declaration).
    return ParameterDescriptor(description=description, read_only=True, dynamic_typing=True)


def _parameters_text() -> str:
    lines = ["parameters (--ros-args -p name:=value, or a 'recorder:' section), all read-only:"]
    for name, (default, description, valid) in RECORDER_PARAMETERS.items():
        shown = "unset" if default is None else repr(default)
        lines.append(f"  {name} = {shown}  ({valid})")
        lines.append(f"      {description}")
    return "\n".join(lines)


USAGE = Usage(
    prog="recorder",
    doc=__doc__ or "",
    subscribes=(
        Topic(
            "(discovered)", "any type", "every topic with a publisher, as topics/topic_regex say"
        ),
    ),
    parameters=_parameters_text(),
    parameter_names=tuple(sorted(RECORDER_PARAMETERS)),
)


def _unusable(bag_dir: Path, error: OSError) -> Path:
    """The path that stopped the bag directory: a file in its way, else the error's path."""
    for path in (*reversed(bag_dir.parents), bag_dir):
        if path.exists() and not path.is_dir():
            return path
    return Path(error.filename) if error.filename else bag_dir


def _stamp_reader(type_name: str) -> Callable[[bytes], int] | None:
    """Return a function reading the leading stamp (ns) of this type's CDR, or None."""
    return leading_stamp_ns if schemas.has_leading_stamp(type_name) else None


def _offered(qos: QoSProfile) -> OfferedQos:
    """A publisher's QoS profile as rosbag2 records it."""
    return OfferedQos(
        history=qos.history.name.lower(),
        depth=qos.depth,
        reliability=qos.reliability.name.lower(),
        durability=qos.durability.name.lower(),
        deadline_ns=qos.deadline.nanoseconds,
        lifespan_ns=qos.lifespan.nanoseconds,
        liveliness=qos.liveliness.name.lower(),
        liveliness_lease_duration_ns=qos.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions,
    )


class _LostMessages:
    """The count of a subscription's messages that DDS reports lost, polled.

    rclpy's ``message_lost`` event callbacks deadlock with the EventsExecutor of these
    wheels now and then (take_event against the listener: rmw_fastrtps #890); reading the
    same status from a timer does not, so the recorder polls it.
    """

    def __init__(self, subscription: Subscription) -> None:
        with subscription.handle:
            self._event = _rclpy.EventHandle(
                subscription.handle, QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST
            )
        self.total = 0

    def poll(self) -> int:
        """Read the status; return how many more were lost since the last poll."""
        with self._event:
            status = self._event.take_event()
        if status is None or status.total_count <= self.total:
            return 0
        more, self.total = status.total_count - self.total, status.total_count
        return more

    def destroy(self) -> None:
        """Release the event before its subscription goes."""
        self._event.destroy_when_not_in_use()


class _ParameterQuery:
    """Ask one loop node for its values of the parameter table, as ``ros2 param dump`` does.

    ListParameters, then GetParameters for the listed names that the table declares for
    the node. Nothing blocks: ``poll`` (on the discovery timer) sends a request when the
    node's services are up and none is in flight, and the answers arrive in done-callbacks.
    """

    def __init__(self, recorder: Node, node: str, on_answer: Callable[[], None]) -> None:
        self.node = node
        self.values: dict[str, Any] | None = None  # None until the node has answered
        self._logger = recorder.get_logger()
        self._declared = {spec.name for spec in node_parameters(node)}
        self._list = recorder.create_client(ListParameters, f"{node}/list_parameters")
        self._get = recorder.create_client(GetParameters, f"{node}/get_parameters")
        self._on_answer = on_answer
        self._pending: tuple[Client, Future] | None = None
        self._sent = 0.0

    def poll(self) -> None:
        """Send the first request if the node is up and nothing is in flight (or overdue)."""
        if self.values is not None:
            return
        if self._pending is not None:
            if time.monotonic() - self._sent < REQUEST_TIMEOUT_S:
                return
            client, future = self._pending
            client.remove_pending_request(future)  # a late answer to it is dropped
            self._pending = None
        if self._list.service_is_ready() and self._get.service_is_ready():
            self._send(self._list, ListParameters.Request(), self._on_list)

    def _send(self, client: Client, request: Any, on_done: Callable[[Future], None]) -> None:
        future = client.call_async(request)
        self._pending = (client, future)
        self._sent = time.monotonic()
        future.add_done_callback(on_done)

    def _on_list(self, future: Future) -> None:
        names = sorted(set(future.result().result.names) & self._declared)
        self._send(
            self._get,
            GetParameters.Request(names=names),
            lambda done: self._on_get(names, done),
        )

    def _on_get(self, names: list[str], future: Future) -> None:
        self._pending = None
        answered = zip(names, future.result().values, strict=True)
        values = {name: parameter_value_to_python(value) for name, value in answered}
        self.values = {name: value for name, value in values.items() if value is not None}
        self._logger.info(f"collected {len(self.values)} parameters of {self.node}")
        self._on_answer()


class Recorder(Node):
    """Record the graph's topics to ``output_dir/run_name`` (a rosbag2 MCAP bag directory).

    The graph's own topics (``wire.TOPIC_TYPES``) are subscribed at once, with the QoS the
    graph publishes them with, so that nothing is missed while discovery runs; other
    topics as they are discovered. Reliable topics keep all messages (``recording_qos``);
    what DDS still reports lost is counted per topic in ``lost``, logged and stored in the
    bag. A write that the file system refuses (a full disk) stops the recording, not the
    process: ``failure`` says why, and the bag keeps, finished, what it held.
    """

    def __init__(
        self,
        node_name: str = "recorder",
        *,
        shared: Collection[str] | None = None,
        collect_run_info: bool = False,
        **node_options: Any,
    ) -> None:
        """Declare the parameters and open the bag; raise ConfigError if either fails.

        ``shared``: refuse overrides of parameters the recorder does not declare, except
        these (names that a ``/**`` section sets for the other nodes); None: no such check.
        ``collect_run_info``: ask the loop nodes for their parameters and store them as the
        run information (off in the composed graph, which writes its own).
        """
        super().__init__(node_name, **node_options)
        self.settings = self._read_settings()
        if shared is not None:
            refuse_undeclared(self, USAGE.parameter_names, shared)
        self._writer = self._open_bag()
        self._started = datetime.now(timezone.utc).isoformat()
        self._by_topic: dict[str, Any] = {}  # topic -> subscription, None if refused
        self._types: dict[str, str] = {}  # topic -> type of its subscription
        self._registered: set[str] = set()  # topics with a channel in the bag
        self._lost_counters: dict[str, _LostMessages] = {}
        #: Messages per topic that DDS reported lost before they reached the recorder.
        self.lost: dict[str, int] = {}
        #: Why writing stopped (a write the file system refused); None while it records.
        self.failure: str | None = None
        self._after_failure = 0  # messages received once writing had stopped
        #: Stamp (ns) of the first /clock recorded: lockstep sim time starts at 0, so a later
        #: one means that the bag misses the run's first steps. None: no /clock yet.
        self.first_clock_ns: int | None = None
        self._writer.add_metadata(RECORDER_INFO, self.recorder_info())
        self._reported = False
        self._queries = (
            [_ParameterQuery(self, node, self._store_run_info) for node in NODES]
            if collect_run_info
            else []
        )
        if self._queries:
            self._store_run_info()  # a bag closed before any answer still says who is missing
        for topic, type_name in wire.TOPIC_TYPES.items():
            if self.settings.wants(topic):
                self._subscribe(topic, type_name, [_offered(TOPIC_QOS[topic])])
        self.create_timer(self.settings.discovery_period_s, self._on_discovery_timer)
        self.create_timer(self.settings.flush_period_s, self._flush)
        self.discover()
        self.get_logger().info(f"recording to {self.settings.bag_dir}")

    @property
    def bag_dir(self) -> Path:
        """The bag directory being written."""
        return self.settings.bag_dir

    @property
    def recorded_topics(self) -> list[str]:
        """Topics subscribed so far."""
        return [topic for topic, sub in self._by_topic.items() if sub is not None]

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic (after a failed write: those the bag holds)."""
        return self._writer.counts

    @property
    def not_written(self) -> int:
        """Messages received that the bag does not hold (after a failed write).

        The bag's messages and these are every message received; with ``lost``, every
        message published.
        """
        return self._writer.not_written + self._after_failure

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Store an MCAP metadata record (e.g. run information) in the bag."""
        self._writer.add_metadata(name, data)

    @property
    def missing_nodes(self) -> list[str]:
        """Loop nodes asked for their parameters that have not answered yet."""
        return [query.node for query in self._queries if query.values is None]

    def run_info(self) -> dict[str, str]:
        """The loop nodes' parameters collected so far, in the composed graph's format."""
        params = {query.node: query.values for query in self._queries if query.values is not None}
        return run_info_record(
            params, source="recorder", missing_nodes=json.dumps(self.missing_nodes)
        )

    def recorder_info(self) -> dict[str, str]:
        """The recorder's own record: who recorded, and what the bag lacks and why."""
        return {
            "version": __version__,
            "node": self.get_fully_qualified_name(),
            "run_name": self.settings.run_name,
            "started": self._started,
            "lost": json.dumps(self.lost),  # per topic, as DDS reported them
            "write_failure": self.failure or "",
            "not_written": str(self.not_written),
            "first_clock_ns": "" if self.first_clock_ns is None else str(self.first_clock_ns),
            "missed_start": self.missed_start,
        }

    @property
    def missed_start(self) -> str:
        """What the bag lacks of the run's beginning, in one phrase (empty: nothing known).

        In lockstep the plant's first /clock is t = 0; a bag whose first /clock is later
        began after the run did (the recorder was started late, or discovered the graph
        late). A realtime run publishes no /clock, and a replayed realtime bag's /clock is
        wall time (past WALL_CLOCK_NS): there it cannot be told.
        """
        first = self.first_clock_ns
        if not first or first >= WALL_CLOCK_NS:
            return ""
        return (
            f"the bag does not begin at the run's first step: its first {wire.CLOCK} is "
            f"t={first / wire.NS_PER_S:.3f} s (start the recorder first and run the graph "
            "with --wait-for-recorder)"
        )

    def problems(self) -> str:
        """What the bag lacks, in one phrase (empty: nothing): lost messages, a write failure."""
        self._count_lost()
        parts = [self.missed_start] if self.missed_start else []
        if self.failure is not None:
            parts.append(
                f"recording stopped ({self.failure}); the bag holds "
                f"{sum(self.counts.values())} messages, {self.not_written} received are not in it"
            )
        if any(self.lost.values()):
            per_topic = ", ".join(f"{t}={n}" for t, n in sorted(self.lost.items()) if n)
            parts.append(
                f"{sum(self.lost.values())} messages lost before the recorder: {per_topic}"
            )
        return "; ".join(parts)

    def discover(self) -> None:
        """Subscribe to every wanted topic with a publisher; give each its channel in the bag."""
        if self._writer.closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if not self.settings.wants(topic) or topic in self._registered:
                continue
            if topic not in self._by_topic:
                if len(types) != 1:
                    self.get_logger().warning(
                        f"not recording {topic}: it has several types {types}"
                    )
                    self._by_topic[topic] = None
                    continue
                publishers = self.get_publishers_info_by_topic(topic)
                if publishers:
                    self._subscribe(topic, types[0], [_offered(p.qos_profile) for p in publishers])
                    self._register(topic, publishers)
            elif self._by_topic[topic] is not None and self._types[topic] in types:
                publishers = self.get_publishers_info_by_topic(topic)  # an announced topic
                if publishers:
                    self._register(topic, publishers)

    def close(self) -> None:
        """Finish the bag and log the counts; idempotent and safe in a signal handler."""
        if not self._writer.closed and not self._reported:
            self._count_lost()
            with suppress(BagError):  # busy (a signal in a write), or nothing more fits
                self._writer.add_metadata(RECORDER_INFO, self.recorder_info())
        self._writer.close()  # deferred to the end of a write that a signal interrupted
        if self._writer.closed and not self._reported:
            self._reported = True
            self.failure = self.failure or self._writer.failure
            counts = self._writer.counts
            per_topic = ", ".join(f"{t}={n}" for t, n in sorted(counts.items()))
            self.get_logger().info(
                f"recorded {sum(counts.values())} messages on {len(counts)} topics to "
                f"{self.settings.bag_dir}: {per_topic}"
            )
            problems = self.problems()
            if problems:
                self.get_logger().warning(f"the bag is incomplete: {problems}")
            if self.missing_nodes:
                self.get_logger().warning(
                    f"the run information lacks {', '.join(self.missing_nodes)}: "
                    "they never answered the parameter requests"
                )

    def destroy_node(self) -> None:
        """Finish the bag, then destroy the node."""
        self.close()
        for counter in self._lost_counters.values():
            counter.destroy()
        super().destroy_node()

    def _subscribe(self, topic: str, type_name: str, offered: list[OfferedQos]) -> None:
        """Subscribe to ``topic``; its channel is added when its publishers are known."""
        write = self._writer.write
        stamp_ns = _stamp_reader(type_name)
        is_clock = topic == wire.CLOCK

        def on_message(data: bytes) -> None:
            if is_clock and self.first_clock_ns is None:
                self._first_clock(data)
            if topic not in self._registered:
                self._register(topic, self.get_publishers_info_by_topic(topic))
            if self._by_topic[topic] is None:  # its channel was refused
                return
            if self.failure is not None:
                self._after_failure += 1
                return
            try:
                write(topic, data, time.time_ns(), stamp_ns(data) if stamp_ns else None)
            except BagWriteError as error:
                self._stop_writing(error)
            except BagError:
                if not self._writer.closed:
                    raise

        self._types[topic] = type_name
        subscription = self.create_subscription(
            schemas.message_class(type_name),
            topic,
            on_message,
            recording_qos(offered, self.settings.queue_depth),
            raw=True,
        )
        self._by_topic[topic] = subscription
        self._lost_counters[topic] = _LostMessages(subscription)

    def _first_clock(self, data: bytes) -> None:
        """The first /clock: if it is not t = 0, say at once that the bag missed the start."""
        try:
            self.first_clock_ns = leading_stamp_ns(data)
        except BagError:
            return
        if self.missed_start:
            self.get_logger().warning(self.missed_start)
            with suppress(BagError):  # stored now, so a killed recorder's bag says it too
                self._writer.add_metadata(RECORDER_INFO, self.recorder_info())

    def _register(self, topic: str, publishers: list[TopicEndpointInfo]) -> None:
        """Add ``topic``'s channel, with its publishers' offered QoS (or the graph's)."""
        if topic in self._registered or self.failure is not None:
            return
        self._registered.add(topic)
        type_name = self._types[topic]
        offered = [_offered(p.qos_profile) for p in publishers]
        if not offered and topic in TOPIC_QOS:
            offered = [_offered(TOPIC_QOS[topic])]
        type_hash = str(publishers[0].topic_type_hash) if publishers else ""
        try:
            self._writer.add_topic(topic, type_name, offered_qos=offered, type_hash=type_hash)
        except BagError as exc:
            self.get_logger().error(f"not recording {topic}: {exc}")
            self._by_topic[topic] = None  # its messages are ignored from now on
            return
        self.get_logger().info(f"recording {topic} [{type_name}]")

    def _count_lost(self) -> None:
        """Add what DDS reports lost since the last poll; say so the first time per topic."""
        for topic, counter in self._lost_counters.items():
            more = counter.poll()
            if more and not self.lost.get(topic):
                self.get_logger().warning(
                    f"{more} messages of {topic} lost before they reached the recorder "
                    "(DDS reports them); the totals are logged and stored in the bag at the end"
                )
            if more:
                self.lost[topic] = self.lost.get(topic, 0) + more

    def _stop_writing(self, error: BagWriteError) -> None:
        """A write failed: say so once; the bag keeps what it held and is finished on close."""
        self.failure = str(error)
        self.get_logger().error(
            f"recording stopped: {error}; the bag keeps the {sum(self.counts.values())} "
            "messages written before, finished when the recorder stops"
        )

    def _on_discovery_timer(self) -> None:
        self._count_lost()
        self.discover()
        for query in self._queries:
            query.poll()

    def _store_run_info(self) -> None:
        """Write the run information so far; rewritten as nodes answer (the last record wins)."""
        if not self._writer.closed and self.failure is None:
            self._writer.add_metadata(wire.RUN_INFO, self.run_info())

    def _flush(self) -> None:
        if self._writer.closed or self.failure is not None:
            return
        try:
            self._writer.flush()
        except BagWriteError as error:
            self._stop_writing(error)

    def _open_bag(self) -> BagWriter:
        """The bag's writer; a time-stamped name (run_name unset) gets ``-2`` if it is taken."""
        try:
            if not self.get_parameter("run_name").value:  # two recorders in the same second
                bag_dir = fresh_directory(self.settings.output_dir, self.settings.run_name)
                self.settings = replace(self.settings, run_name=bag_dir.name)
            return BagWriter(
                self.settings.bag_dir,
                compression=self.settings.compression,
                split_size_bytes=int(self.settings.split_size_mb * 1_000_000),
                split_duration_ns=int(self.settings.split_duration_s * wire.NS_PER_S),
            )
        except OSError as error:
            raise ConfigError(
                f"cannot record to {_unusable(self.settings.bag_dir, error)}: "
                f"{error.strerror or error}"
            ) from None

    def _read_settings(self) -> RecorderSettings:
        values: dict[str, Any] = {}
        for name, (default, description, _) in RECORDER_PARAMETERS.items():
            value = self.declare_parameter(name, default, _descriptor(description)).value
            values[name] = _typed(name, value, default)
        regex = values["topic_regex"]
        try:
            re.compile(regex)
        except re.error as exc:
            raise ConfigError(f"topic_regex={regex!r} is not a regular expression: {exc}") from None
        run_name = values["run_name"] or datetime.now(timezone.utc).strftime("run_%Y%m%d_%H%M%S")
        return RecorderSettings(
            topics=values["topics"],
            topic_regex=regex,
            output_dir=Path(values["output_dir"]),
            run_name=_plain_name(run_name),
            compression=require_choice(
                "compression", values["compression"], ("none", "zstd", "lz4"), "recorder"
            ),
            split_size_mb=_split("split_size_mb", values["split_size_mb"], MIN_SPLIT_MB, "MB"),
            split_duration_s=_split(
                "split_duration_s", values["split_duration_s"], MIN_SPLIT_S, "s"
            ),
            queue_depth=int(require_positive("queue_depth", values["queue_depth"])),
            discovery_period_s=require_positive("discovery_period_s", values["discovery_period_s"]),
            flush_period_s=require_positive("flush_period_s", values["flush_period_s"]),
        )


def _typed(name: str, value: Any, default: Any) -> Any:
    """``value`` if it has the type of ``default`` (an int for a float), else ConfigError."""
    given = f"recorder.{name}={value!r}"
    if default is None:  # the topic list: unset, one name or a list
        if value is None:
            return ()
        if isinstance(value, str):
            return (value,)
        if isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
            return tuple(value)
        raise ConfigError(f"{given} is not a list of topic names")
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{given} is not a string (to pass a number as text: \"'{value}'\")")
        return value
    if not isinstance(value, int | float) or isinstance(value, bool):
        raise ConfigError(f"{given} is not a number")
    if isinstance(default, int):
        if not float(value).is_integer():  # 1.5, inf and nan
            raise ConfigError(f"{given} is not an integer")
        return int(value)
    return value


def _plain_name(run_name: str) -> str:
    """``run_name`` if it is one plain directory name, else ConfigError (no ``..``, no ``/``)."""
    separators = {os.sep, os.altsep or os.sep, "\0"}
    if run_name in {".", ".."} or any(s in run_name for s in separators):
        raise ConfigError(
            f"recorder.run_name={run_name!r} is not a plain name: expected one directory "
            "name for the bag inside output_dir (no '/', not '.' or '..')"
        )
    return run_name


def _split(name: str, value: float, least: float, unit: str) -> float:
    """A split size or duration: 0 (no split) or at least ``least``, else ConfigError."""
    number = require_non_negative(name, value, "recorder")
    if 0.0 < number < least:
        raise ConfigError(
            f"{name}={value!r} is out of range for recorder: expected 0 (no split) or "
            f"{name} >= {least:g} {unit} (smaller splits make thousands of files)"
        )
    return number


def _drain(process: RosProcess, recorder: Recorder) -> None:
    """Take the messages already delivered before the bag is finished (see DRAIN_QUIET_S).

    A publisher's message is acknowledged once it is in the recorder's reader queue, not
    once it is written: a stop right after must not lose it.
    """
    started = time.monotonic()
    quiet_since, seen = started, sum(recorder.counts.values())
    while process.context.ok() and time.monotonic() - started < DRAIN_LIMIT_S:
        process.executor.spin_once(timeout_sec=0.02)
        now, count = time.monotonic(), sum(recorder.counts.values())
        if count != seen:
            quiet_since, seen = now, count
        elif now - quiet_since >= DRAIN_QUIET_S:
            return


def main(argv: list[str] | None = None) -> int:
    """Run a recorder until SIGINT or SIGTERM; ROS arguments set the parameters."""

    def record(process: RosProcess, _: argparse.Namespace, arguments: RosArguments) -> int:
        shared = arguments.wildcard_names() & graph_parameter_names()
        given = values_as_overrides(arguments.node_values("recorder"))
        recorder = process.add(
            Recorder(
                context=process.context,
                parameter_overrides=given,
                shared=shared,
                collect_run_info=True,
            )
        )
        process.spin()
        _drain(process, recorder)
        return 0

    return run_executable(argv, USAGE, record)


if __name__ == "__main__":
    sys.exit(main())
