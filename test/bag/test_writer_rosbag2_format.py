"""Our MCAP files as rosbag2 Jazzy writes them: the rosbag2 record and the schema text."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from bag_helpers import TOPICS
from mcap.reader import make_reader
from mcap.writer import Writer
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from sensor_msgs.msg import JointState

from shaped_control.bag import schemas
from shaped_control.bag.reader import TruncatedBagWarning, open_bag
from shaped_control.bag.writer import BagWriter
from shaped_control.core.errors import BagError

JS = "sensor_msgs/msg/JointState"
SEP = "=" * 80
CUSTOM = {"operator": "lab 2", "scenario": "smc+zvd"}


def msg_file(package: str, name: str) -> str:
    path = Path(get_package_share_directory(package)) / "msg" / f"{name}.msg"
    return path.read_bytes().decode("utf-8")


def write_split_bag(bag_dir: Path, steps: int = 2000) -> None:
    """Two JointState topics, 1 ms apart, split every 0.5 s of log time."""
    with BagWriter(bag_dir, split_duration_ns=500_000_000, custom_data=CUSTOM) as writer:
        writer.add_topic("/plant/measured", JS)
        writer.add_topic("/plant/truth", JS)
        writer.add_metadata("shaped_control", {"run": "{}"})
        for k in range(steps):
            x = 0.001 * k
            data = serialize_message(
                JointState(name=["m1"], position=[x], velocity=[x], effort=[x])
            )
            writer.write("/plant/measured", data, 10**12 + k * 1_000_000)
            writer.write("/plant/truth", data, 10**12 + k * 1_000_000 + 1)


def rosbag2_records(path: Path) -> list[dict[str, str]]:
    """The ``rosbag2`` metadata records of a finished file, in file order (plain mcap)."""
    with path.open("rb") as stream:
        return [
            dict(m.metadata) for m in make_reader(stream).iter_metadata() if m.name == "rosbag2"
        ]


def test_every_split_file_carries_the_bag_metadata_as_rosbag2_does(tmp_path: Path) -> None:
    write_split_bag(tmp_path / "run")
    files = open_bag(tmp_path / "run").files
    assert len(files) >= 3
    listed = yaml.safe_load((tmp_path / "run" / "metadata.yaml").read_text())
    counted = 0
    for number, path in enumerate(files):
        records = rosbag2_records(path)
        assert len(records) == 2  # written when the file is opened and before it is finished
        assert all(set(record) == {"serialized_metadata"} for record in records)
        info = yaml.safe_load(records[-1]["serialized_metadata"])
        assert list(info) == list(listed["rosbag2_bagfile_information"])
        assert info["version"] == 9 and info["storage_identifier"] == "mcap"
        assert info["ros_distro"] == "jazzy" and info["custom_data"] == CUSTOM
        assert info["relative_file_paths"] == [f.name for f in files[: number + 1]]
        in_file = open_bag(path).message_count
        counted += in_file
        assert info["message_count"] == counted and info["files"][-1]["message_count"] == in_file
        assert {
            t["topic_metadata"]["name"]: t["message_count"]
            for t in info["topics_with_message_count"]
        } == {
            "/plant/measured": counted // 2,
            "/plant/truth": counted // 2,
        }
        assert {t["topic_metadata"]["type"] for t in info["topics_with_message_count"]} == {JS}
    assert counted == 4000
    assert info == listed["rosbag2_bagfile_information"]  # the last file holds the whole bag
    opened = yaml.safe_load(rosbag2_records(files[0])[0]["serialized_metadata"])
    assert opened["message_count"] == 0 and opened["topics_with_message_count"] == []
    assert opened["ros_distro"] == "jazzy" and opened["custom_data"] == CUSTOM


def test_a_lone_mcap_keeps_the_distro_and_custom_data(tmp_path: Path) -> None:
    write_split_bag(tmp_path / "run")
    whole = open_bag(tmp_path / "run")
    assert (whole.ros_distro, whole.custom_data) == ("jazzy", CUSTOM)
    assert whole.metadata() == {"shaped_control": {"run": "{}"}}  # rosbag2's record is not ours
    (tmp_path / "copies").mkdir()
    for path in whole.files:
        alone = open_bag(shutil.copy(path, tmp_path / "copies"))
        assert (alone.ros_distro, alone.custom_data) == ("jazzy", CUSTOM)
    (tmp_path / "run" / "metadata.yaml").unlink()
    unlisted = open_bag(tmp_path / "run")
    assert (unlisted.ros_distro, unlisted.custom_data) == ("jazzy", CUSTOM)
    assert unlisted.message_count == 4000


def test_metadata_yaml_wins_over_the_record(tmp_path: Path) -> None:
    write_split_bag(tmp_path / "run", steps=10)
    listed = tmp_path / "run" / "metadata.yaml"
    listed.write_text(listed.read_text().replace("operator: lab 2", "operator: lab 3"))
    assert open_bag(tmp_path / "run").custom_data == {**CUSTOM, "operator": "lab 3"}


def test_a_killed_file_keeps_the_record_written_at_open(tmp_path: Path) -> None:
    writer = BagWriter(tmp_path / "killed", chunk_size_bytes=4096, custom_data=CUSTOM)
    writer.add_topic("/plant/measured", JS)
    for k in range(500):
        writer.write("/plant/measured", serialize_message(JointState(position=[k])), k + 1)
    writer.flush()
    (path,) = writer.paths
    snapshot = path.read_bytes()  # what a SIGKILL now would leave
    writer.close()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(snapshot[: len(snapshot) * 3 // 4])
    with pytest.warns(TruncatedBagWarning):
        bag = open_bag(cut)
    assert (bag.ros_distro, bag.custom_data) == ("jazzy", CUSTOM)


def mcap_with_rosbag2_record(path: Path, record: dict[str, str] | None) -> None:
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2")
        if record is not None:
            writer.add_metadata("rosbag2", record)
        writer.finish()


def test_foreign_rosbag2_records(tmp_path: Path) -> None:
    mcap_with_rosbag2_record(tmp_path / "iron.mcap", {"ROS_DISTRO": "iron"})
    iron = open_bag(tmp_path / "iron.mcap")
    assert (iron.ros_distro, iron.custom_data) == ("iron", {})
    mcap_with_rosbag2_record(tmp_path / "bare.mcap", None)
    bare = open_bag(tmp_path / "bare.mcap")
    assert (bare.ros_distro, bare.custom_data) == ("", {})
    mcap_with_rosbag2_record(tmp_path / "bad.mcap", {"serialized_metadata": "a: [1"})
    with pytest.raises(BagError, match=r"rosbag2 record of .*bad\.mcap is not rosbag2 metadata"):
        _ = open_bag(tmp_path / "bad.mcap").ros_distro
    with BagWriter(tmp_path / "mine") as writer, pytest.raises(BagError, match="rosbag2's own"):
        writer.add_metadata("rosbag2", {"ROS_DISTRO": "humble"})


def test_schema_text_is_laid_out_as_rosbag2_writes_it() -> None:
    joint_state = msg_file("sensor_msgs", "JointState")
    header = msg_file("std_msgs", "Header")
    time = msg_file("builtin_interfaces", "Time")
    expected = (
        f"{joint_state}\n{SEP}\nMSG: std_msgs/Header\n{header}"
        f"\n{SEP}\nMSG: builtin_interfaces/Time\n{time}"
    )
    text = schemas.message_definition(JS)
    assert text == expected
    assert joint_state.endswith("float64[] effort\n")  # so a blank line precedes the first "="
    assert f"float64[] effort\n\n{SEP}\nMSG: std_msgs/Header\n# Standard metadata" in text
    assert f"string frame_id\n\n{SEP}\nMSG: builtin_interfaces/Time\n# This message" in text
    assert text.endswith("uint32 nanosec\n")


@pytest.mark.parametrize(
    ("type_name", "headers"),
    [
        ("rosgraph_msgs/msg/Clock", ["builtin_interfaces/Time"]),
        (
            "trajectory_msgs/msg/JointTrajectory",
            [
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "trajectory_msgs/JointTrajectoryPoint",
                "builtin_interfaces/Duration",
            ],
        ),
        (
            "diagnostic_msgs/msg/DiagnosticArray",
            [
                "diagnostic_msgs/DiagnosticStatus",
                "diagnostic_msgs/KeyValue",
                "std_msgs/Header",
                "builtin_interfaces/Time",
            ],
        ),
    ],
)
def test_dependencies_come_depth_first_in_sorted_order(type_name: str, headers: list[str]) -> None:
    text = schemas.message_definition(type_name)
    assert [line[5:] for line in text.split("\n") if line.startswith("MSG: ")] == headers
    assert text.count(f"\n\n{SEP}\nMSG: ") == len(headers)


def test_rosbags_reads_every_project_type_from_the_schema_text_alone(tmp_path: Path) -> None:
    names = {f"{cls.__module__.partition('.')[0]}/msg/{cls.__name__}" for cls in TOPICS.values()}
    with BagWriter(tmp_path / "all") as writer:
        for topic, cls in TOPICS.items():
            writer.add_topic(topic, f"{cls.__module__.partition('.')[0]}/msg/{cls.__name__}")
    with tmp_path.joinpath("all", "all_0.mcap").open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and {s.name for s in summary.schemas.values()} == names
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    for schema in summary.schemas.values():
        assert schema.data == schemas.message_definition(schema.name).encode()
        parsed = get_types_from_msg(schema.data.decode(), schema.name)
        assert len(parsed) >= 2  # the type and what it depends on
        assert {name: parsed[name] for name in parsed} == {
            name: jazzy.fielddefs[name] for name in parsed
        }


def test_rosbags_decodes_the_split_bag_with_no_known_types(tmp_path: Path) -> None:
    write_split_bag(tmp_path / "run", steps=1500)
    with AnyReader([tmp_path / "run"], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        positions = [
            reader.deserialize(raw, connection.msgtype).position.tolist()
            for connection, _, raw in reader.messages()
            if connection.topic == "/plant/measured"
        ]
    assert positions == [[0.001 * k] for k in range(1500)]
