"""BagWriter and BagReader on real MCAP files: compression, splitting, kills, corrupt input."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from shaped_control.bag.reader import TruncatedBagWarning, open_bag
from shaped_control.bag.rosbag2 import OfferedQos
from shaped_control.bag.writer import BagWriter
from shaped_control.core.errors import BagError, ConfigError

JS = "sensor_msgs/msg/JointState"


def joint_state(step: int) -> JointState:
    message = JointState(name=["m1"], position=[0.001 * step], velocity=[-0.5 * step])
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(step * 1_000_000, 10**9)
    return message


def write_bag(bag_dir: Path, steps: int, **options: object) -> list[JointState]:
    """Write ``steps`` JointStates on two topics, 1 ms apart in log time."""
    messages = [joint_state(k) for k in range(steps)]
    with BagWriter(bag_dir, **options) as writer:
        writer.add_topic("/plant/measured", JS, offered_qos=[OfferedQos(depth=100)])
        writer.add_topic("/plant/truth", JS)
        writer.add_metadata("shaped_control", {"run": '{"scenario": "test"}'})
        for k, message in enumerate(messages):
            data = serialize_message(message)
            writer.write("/plant/measured", data, 10**12 + k * 1_000_000, k * 1_000_000)
            writer.write("/plant/truth", data, 10**12 + k * 1_000_000 + 1)
    return messages


@pytest.mark.parametrize("compression", ["none", "zstd", "lz4"])
def test_compression_round_trip(tmp_path: Path, compression: str) -> None:
    messages = write_bag(tmp_path / "bag", 3000, compression=compression)
    (path,) = (tmp_path / "bag").glob("*.mcap")
    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    expected = "" if compression == "none" else compression
    assert summary and {c.compression for c in summary.chunk_indexes} == {expected}
    bag = open_bag(tmp_path / "bag")
    assert [m for _, m in bag.decoded("/plant/measured")] == messages
    assert bag.topics()["/plant/measured"].offered_qos == (OfferedQos(depth=100),)
    assert bag.metadata() == {"shaped_control": {"run": '{"scenario": "test"}'}}
    with AnyReader([tmp_path / "bag"], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        assert reader.message_count == 6000


@pytest.mark.parametrize(
    ("option", "value"), [("split_size_bytes", 60_000), ("split_duration_ns", 500_000_000)]
)
def test_splitting_makes_several_readable_files(tmp_path: Path, option: str, value: int) -> None:
    write_bag(tmp_path / "run", 2000, compression="zstd", **{option: value})
    files = sorted((tmp_path / "run").glob("*.mcap"), key=lambda f: int(f.stem.split("_")[-1]))
    assert len(files) >= 3
    assert [f.name for f in files] == [f"run_{i}.mcap" for i in range(len(files))]
    per_file = [open_bag(f).message_count for f in files]
    assert all(per_file) and sum(per_file) == 4000
    assert all("shaped_control" in open_bag(f).metadata() for f in files)
    whole = open_bag(tmp_path / "run")
    assert {t: i.count for t, i in whole.topics().items()} == {
        "/plant/measured": 2000,
        "/plant/truth": 2000,
    }
    assert [m.publish_time_ns for m in whole.messages(["/plant/measured"])] == [
        k * 1_000_000 for k in range(2000)
    ]
    with AnyReader([tmp_path / "run"], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        assert reader.message_count == 4000


@pytest.mark.slow
def test_unfinished_file_reads_up_to_its_last_complete_chunk(tmp_path: Path) -> None:
    writer = BagWriter(tmp_path / "killed", chunk_size_bytes=8192)
    writer.add_topic("/plant/measured", JS)
    for k in range(1000):
        writer.write("/plant/measured", serialize_message(joint_state(k)), k + 1)
    writer.flush()
    (path,) = writer.paths
    snapshot = path.read_bytes()  # what a SIGKILL now would leave
    writer.close()
    counts = []
    for cut in range(len(snapshot) // 2, len(snapshot) + 1, 997):
        copy = tmp_path / f"cut_{cut}.mcap"
        copy.write_bytes(snapshot[:cut])
        with pytest.warns(TruncatedBagWarning, match="never finished"):
            bag = open_bag(copy)
        assert bag.truncated
        decoded = [m for _, m in bag.decoded("/plant/measured")]
        assert decoded == [joint_state(k) for k in range(len(decoded))]
        counts.append(len(decoded))
    assert counts == sorted(counts) and counts[0] > 0 and counts[-1] == 1000


def test_close_from_a_signal_handler_leaves_a_finished_bag(tmp_path: Path) -> None:
    writer = BagWriter(tmp_path / "sig", chunk_size_bytes=4096)
    writer.add_topic("/plant/measured", JS)
    previous = signal.signal(signal.SIGALRM, lambda *_: writer.close())
    signal.setitimer(signal.ITIMER_REAL, 0.3)
    data = serialize_message(joint_state(1))
    written = 0
    try:
        while not writer.closed:
            try:
                writer.write("/plant/measured", data, written + 1)
            except BagError:  # the alarm closed the bag between the check and the write
                assert writer.closed
                break
            written += 1
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    bag = open_bag(tmp_path / "sig")
    assert not bag.truncated and bag.message_count == written > 0
    assert (tmp_path / "sig" / "metadata.yaml").is_file()
    writer.close()  # idempotent


def test_writer_refuses_bad_options_and_misuse(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="compression='gzip' is not a known choice"):
        BagWriter(tmp_path / "a", compression="gzip")
    with pytest.raises(ConfigError, match="split_size_bytes=-1 is out of range"):
        BagWriter(tmp_path / "a", split_size_bytes=-1)
    with BagWriter(tmp_path / "b") as writer:
        with pytest.raises(BagError, match="not registered"):
            writer.write("/nope", b"\x00\x01\x00\x00", 1)
        with pytest.raises(BagError, match=r"no definition file|not installed"):
            writer.add_topic("/x", "std_msgs/msg/NoSuchType")
    with pytest.raises(BagError, match="already exists and is not empty"):
        BagWriter(tmp_path / "b")


def mcap_with_profile(path: Path, profile: str) -> None:
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile=profile)
        schema = writer.register_schema("x", "jsonschema", b"{}")
        channel = writer.register_channel("/x", "json", schema)
        writer.add_message(channel, 1, b"{}", 1)
        writer.finish()


def test_corrupt_and_foreign_files_give_a_bag_error(tmp_path: Path) -> None:
    (tmp_path / "notes.mcap").write_text("these are not the bytes you are looking for\n" * 10)
    (tmp_path / "empty.mcap").write_bytes(b"")
    mcap_with_profile(tmp_path / "json.mcap", "")
    (tmp_path / "no_files").mkdir()
    cases = {
        tmp_path / "notes.mcap": "is not an MCAP file",
        tmp_path / "empty.mcap": "is empty",
        tmp_path / "json.mcap": "profile '', not a ROS 2 bag",
        tmp_path / "missing.mcap": "does not exist",
        tmp_path / "no_files": "holds no .mcap file",
    }
    for path, message in cases.items():
        with pytest.raises(BagError, match=message):
            open_bag(path)


def test_damaged_chunk_gives_a_bag_error(tmp_path: Path) -> None:
    write_bag(tmp_path / "bag", 2000, chunk_size_bytes=16384)
    (path,) = (tmp_path / "bag").glob("*.mcap")
    data = bytearray(path.read_bytes())
    middle = len(data) // 3
    data[middle : middle + 64] = bytes(64)
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    bag = open_bag(damaged)
    with pytest.raises(BagError, match=r"damaged\.mcap is corrupt"):
        list(bag.messages())


def test_cli_error_is_one_sentence_not_a_traceback(tmp_path: Path) -> None:
    (tmp_path / "x.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\xff" * 64)
    shutil.copy(tmp_path / "x.mcap", tmp_path / "y.mcap")
    code = (
        "import sys, warnings; warnings.simplefilter('ignore')\n"
        "from shaped_control.bag.reader import open_bag\n"
        "from shaped_control.core.errors import BagError, ConfigError\n"
        "try:\n    open_bag(sys.argv[1]).topics()\nexcept BagError as e:\n    print(e)\n"
        "assert 'rclpy' not in sys.modules\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "x.mcap")],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "x.mcap" in result.stdout and "Traceback" not in result.stdout + result.stderr
