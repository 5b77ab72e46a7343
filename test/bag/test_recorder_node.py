"""The recorder node over real DDS, composed in one process with a publisher, checked by rosbags."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml
from bag_helpers import TOPICS, WAIT_S, make_message, ros_context, spin_until
from mcap.reader import make_reader
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from shaped_control.bag.reader import open_bag
from shaped_control.core.errors import ConfigError
from shaped_control.nodes.recorder import Recorder

pytestmark = pytest.mark.ros

STEPS = 2000  # 7 topics: 14,000 messages
#: Steps published at full speed before the recorder must have caught up: 200 messages a
#: topic, within the depth of 1000, so a slow (loaded) machine loses none either. The
#: writer's throughput is measured in bench/ (bench/run, writer), not here.
BURST = 200


@dataclass
class Recording:
    bag_dir: Path
    published: dict[str, list[object]]
    counts: dict[str, int]


def recorder_params(tmp: Path, run_name: str, **extra: object) -> list[Parameter]:
    values = {"output_dir": str(tmp), "run_name": run_name, **extra}
    return [Parameter(name, value=value) for name, value in values.items()]


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    """Publish the project's topics at full speed and record them in the same process."""
    with ros_context() as ctx:
        source = Node("source", context=ctx)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        publishers = {t: source.create_publisher(cls, t, qos) for t, cls in TOPICS.items()}
        recorder = Recorder(
            context=ctx,
            parameter_overrides=recorder_params(tmp_path_factory.mktemp("rec"), "graph"),
        )
        executor = EventsExecutor(context=ctx)
        executor.add_node(source)
        executor.add_node(recorder)
        assert spin_until(
            executor,
            lambda: all(p.get_subscription_count() > 0 for p in publishers.values()),
            WAIT_S,
        ), f"recorder subscribed to {recorder.recorded_topics} only"
        published: dict[str, list[object]] = {t: [] for t in TOPICS}
        total = STEPS * len(TOPICS)
        for step in range(STEPS):
            for topic, publisher in publishers.items():
                message = make_message(topic, step)
                publisher.publish(message)
                published[topic].append(message)
            for _ in range(len(TOPICS)):
                executor.spin_once(timeout_sec=0)
            if step % BURST == BURST - 1:  # bursts within the queues' depth, at any load
                sent = (step + 1) * len(TOPICS)
                spin_until(executor, lambda n=sent: sum(recorder.counts.values()) >= n, WAIT_S)
        spin_until(executor, lambda: sum(recorder.counts.values()) >= total, WAIT_S)
        counts = recorder.counts
        bag_dir = recorder.bag_dir
        recorder.destroy_node()
        source.destroy_node()
        executor.shutdown()
    return Recording(bag_dir, published, counts)


def assert_same(ours: object, theirs: object, where: str) -> None:
    """Compare an rclpy message with a rosbags-decoded one, field by field."""
    if hasattr(ours, "get_fields_and_field_types"):
        for name in ours.get_fields_and_field_types():
            assert_same(getattr(ours, name), getattr(theirs, name), f"{where}.{name}")
    elif isinstance(ours, (list, tuple)) or hasattr(ours, "tolist"):
        ours_list, theirs_list = list(ours), list(theirs)
        assert len(ours_list) == len(theirs_list), where
        for index, (a, b) in enumerate(zip(ours_list, theirs_list, strict=True)):
            assert_same(a, b, f"{where}[{index}]")
    else:
        if isinstance(ours, bytes):  # a `byte` field: rclpy gives b"\x00", rosbags 0
            ours = ours[0]
        assert ours == theirs, f"{where}: {ours!r} != {theirs!r}"


def test_recording_is_lossless(recording: Recording) -> None:
    assert recording.counts == {t: STEPS for t in TOPICS}


def test_rosbags_decodes_every_message_from_the_bags_own_schemas(recording: Recording) -> None:
    received: dict[str, list[object]] = {t: [] for t in TOPICS}
    with AnyReader([recording.bag_dir], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {t: STEPS for t in TOPICS}
        for connection, _, raw in reader.messages():
            received[connection.topic].append(reader.deserialize(raw, connection.msgtype))
    for topic, messages in recording.published.items():
        assert len(received[topic]) == len(messages)
        for index, (ours, theirs) in enumerate(zip(messages, received[topic], strict=True)):
            assert_same(ours, theirs, f"{topic}[{index}]")


def test_own_reader_decodes_to_rclpy_messages(recording: Recording) -> None:
    bag = open_bag(recording.bag_dir)
    assert not bag.truncated
    topics = bag.topics()
    assert {t: i.count for t, i in topics.items()} == {t: STEPS for t in TOPICS}
    assert topics["/plant/truth"].type_name == "sensor_msgs/msg/JointState"
    decoded = [message for _, message in bag.decoded("/reference/shaped")]
    assert decoded == recording.published["/reference/shaped"]
    raw = list(bag.messages(["/plant/effort"]))
    assert [m.publish_time_ns for m in raw] == [k * 1_000_000 for k in range(STEPS)]
    assert all(a.log_time_ns <= b.log_time_ns for a, b in itertools.pairwise(raw))
    assert bag.metadata()["shaped_control.recorder"]["run_name"] == "graph"


def test_channels_and_schemas_are_rosbag2_mcap(recording: Recording) -> None:
    (path,) = sorted(recording.bag_dir.glob("*.mcap"))
    assert path.name == "graph_0.mcap"
    with path.open("rb") as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    assert summary is not None and summary.chunk_indexes and summary.statistics
    assert all(index.message_index_offsets for index in summary.chunk_indexes)
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == "cdr"
        assert schema.encoding == "ros2msg"
        message_class = TOPICS[channel.topic]
        package = message_class.__module__.partition(".")[0]
        assert schema.name == f"{package}/msg/{message_class.__name__}"
        qos = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert qos[0]["reliability"] == "reliable" and qos[0]["durability"] == "volatile"
        assert qos[0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}
        assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
    metadata = yaml.safe_load((recording.bag_dir / "metadata.yaml").read_text())
    info = metadata["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == STEPS * len(TOPICS)


def test_recorder_parameters_are_validated(tmp_path: Path) -> None:
    with ros_context() as ctx:
        bad = recorder_params(tmp_path, "bad", compression="gzip")
        with pytest.raises(ConfigError, match="compression='gzip' is not a known choice"):
            Recorder(context=ctx, parameter_overrides=bad)
        chosen = recorder_params(tmp_path, "ok", split_size_mb=5, topic_regex="/plant/.*")
        recorder = Recorder(context=ctx, parameter_overrides=chosen)
        assert recorder.settings.split_size_mb == 5.0  # an integer is fine for a float
        assert recorder.settings.wants("/plant/truth")
        assert not recorder.settings.wants("/clock")
        recorder.destroy_node()
        assert open_bag(tmp_path / "ok").message_count == 0


class _Log:
    """A recorder's logger that keeps its warnings."""

    def __init__(self, logger: object) -> None:
        self.logger, self.warnings = logger, []

    def warning(self, message: str) -> None:
        self.warnings.append(message)

    def __getattr__(self, name: str) -> object:
        return getattr(self.logger, name)


@pytest.mark.parametrize(("first_step", "late"), [(0, False), (2605, True)])
def test_a_bag_that_misses_the_first_steps_says_so_in_the_log_and_the_bag(
    tmp_path: Path, first_step: int, late: bool
) -> None:
    """Lockstep sim time starts at 0: a first /clock later than that is a late recorder."""
    steps = range(first_step, first_step + 200)
    with ros_context() as ctx:
        source = Node("source", context=ctx)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        publisher = source.create_publisher(TOPICS["/clock"], "/clock", qos)
        params = recorder_params(tmp_path, "late", topics=["/clock"])
        recorder = Recorder(context=ctx, parameter_overrides=params)
        log = _Log(recorder.get_logger())
        recorder.get_logger = lambda: log  # type: ignore[method-assign]
        executor = EventsExecutor(context=ctx)
        executor.add_node(source)
        executor.add_node(recorder)
        assert spin_until(executor, lambda: publisher.get_subscription_count() > 0, 10.0)
        for step in steps:
            publisher.publish(make_message("/clock", step))
        assert spin_until(executor, lambda: recorder.counts.get("/clock", 0) == len(steps), 15.0)
        recorder.destroy_node()
        source.destroy_node()
        executor.shutdown()
    said = "the bag does not begin at the run's first step: its first /clock is t=2.605 s"
    assert any(said in line for line in log.warnings) == late, log.warnings
    record = open_bag(tmp_path / "late").metadata()["shaped_control.recorder"]
    assert record["first_clock_ns"] == str(first_step * 1_000_000)
    assert (said in record["missed_start"]) == late and (record["missed_start"] == "") != late
