"""The recorder as its own process: SIGINT/SIGTERM finish the bag, SIGKILL leaves a readable one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
import yaml
from bag_helpers import WAIT_S, make_message, ros_context, spin_until
from mcap.reader import make_reader
from rclpy.duration import Duration
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from shaped_control.bag.reader import TruncatedBagWarning, open_bag
from shaped_control.core.errors import BagError

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STEPS = 500
TOPICS = {"/plant/measured": JointState, "/clock": Clock}


def start_recorder(output_dir: Path, run_name: str) -> subprocess.Popen[str]:
    parameters = {
        "output_dir": str(output_dir),
        "run_name": run_name,
        "topics": "[/plant/measured,/clock]",
        "compression": "lz4",
        "flush_period_s": "0.2",
    }
    command = [sys.executable, "-m", "shaped_control.nodes.recorder", "--ros-args"]
    for name, value in parameters.items():
        command += ["-p", f"{name}:={value}"]
    return subprocess.Popen(
        command, env=dict(os.environ), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def _on_disk(bag_dir: Path) -> dict[str, int]:
    """The messages per topic that the bag being written holds on disk so far."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", TruncatedBagWarning)  # it is still being written
            return {t: i.count for t, i in open_bag(bag_dir).topics().items()}
    except (BagError, OSError):  # no file or not a single chunk yet
        return {}


def _wait_until_on_disk(bag_dir: Path, steps: int) -> None:
    """Wait (an event, however loaded the machine) until every message is on disk."""
    deadline = time.monotonic() + WAIT_S
    while _on_disk(bag_dir) != dict.fromkeys(TOPICS, steps):
        assert time.monotonic() < deadline, _on_disk(bag_dir)
        time.sleep(0.1)


def record_and_signal(tmp_path: Path, signum: signal.Signals) -> tuple[int, str]:
    """Record STEPS steps of TOPICS in a recorder process, then send it ``signum``."""
    process = start_recorder(tmp_path, "proc")
    try:
        with ros_context() as ctx:
            node = Node("source", context=ctx)
            qos = QoSProfile(depth=1000)
            publishers = {t: node.create_publisher(c, t, qos) for t, c in TOPICS.items()}
            executor = EventsExecutor(context=ctx)
            executor.add_node(node)
            assert spin_until(
                executor,
                lambda: all(p.get_subscription_count() > 0 for p in publishers.values()),
                WAIT_S,
            ), "the recorder never subscribed"
            for step in range(STEPS):
                for topic, publisher in publishers.items():
                    publisher.publish(make_message(topic, step))
            for publisher in publishers.values():
                assert publisher.wait_for_all_acked(Duration(seconds=WAIT_S))
            _wait_until_on_disk(tmp_path / "proc", STEPS)  # flushed (flush_period_s)
            process.send_signal(signum)
            output, _ = process.communicate(timeout=WAIT_S)
            executor.shutdown()
            node.destroy_node()
    finally:
        process.kill()
    return process.returncode, output


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGINT, signal.SIGTERM])
def test_recorder_process_leaves_a_readable_bag(tmp_path: Path, signum: signal.Signals) -> None:
    returncode, output = record_and_signal(tmp_path, signum)
    bag_dir = tmp_path / "proc"
    if signum == signal.SIGKILL:
        with pytest.warns(TruncatedBagWarning):
            bag = open_bag(bag_dir)
        assert bag.truncated and not (bag_dir / "metadata.yaml").exists()
    else:
        assert returncode == 0, output
        assert f"recorded {2 * STEPS} messages on 2 topics" in output
        bag = open_bag(bag_dir)
        assert not bag.truncated and (bag_dir / "metadata.yaml").is_file()
    assert {t: i.count for t, i in bag.topics().items()} == dict.fromkeys(TOPICS, STEPS)
    stamps = [m.publish_time_ns for m in bag.messages(["/clock"])]
    assert stamps == [k * 1_000_000 for k in range(STEPS)]


def reindex(bag_dir: Path) -> str:
    """``shaped-control reindex BAG`` as a user runs it; its output line."""
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control", "reindex", str(bag_dir)],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == 0 and not done.stderr, done.stderr
    return done.stdout


def test_reindex_makes_a_sigkilled_recording_open_in_rosbags(tmp_path: Path) -> None:
    """As ``ros2 bag reindex``: finished files and metadata.yaml, nothing lost or changed."""
    record_and_signal(tmp_path, signal.SIGKILL)
    bag_dir = tmp_path / "proc"
    with pytest.warns(TruncatedBagWarning):
        salvaged = [
            (m.topic, m.data, m.log_time_ns, m.publish_time_ns)
            for m in open_bag(bag_dir).messages()
        ]
    with pytest.raises(Exception, match=r"metadata file|magic"):  # what rosbags says before
        Reader(bag_dir).open()
    out = reindex(bag_dir)
    assert out.startswith(
        f"reindexed {bag_dir}: 1 file(s), {2 * STEPS} messages; finished proc_0.mcap"
    )
    typestore = get_typestore(Stores.EMPTY)
    with AnyReader([bag_dir], default_typestore=typestore) as reader:
        assert reader.message_count == 2 * STEPS
        decoded = [reader.deserialize(data, c.msgtype) for c, _, data in reader.messages()]
    assert len(decoded) == 2 * STEPS
    (mcap_file,) = bag_dir.glob("*.mcap")
    with mcap_file.open("rb") as stream:  # what the mcap CLI reads: summary and footer
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics.message_count == 2 * STEPS
    bag = open_bag(bag_dir)
    assert not bag.truncated
    assert [(m.topic, m.data, m.log_time_ns, m.publish_time_ns) for m in bag.messages()] == salvaged
    info = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 2 * STEPS and info["relative_file_paths"] == ["proc_0.mcap"]
    assert "finished none (every file was finished)" in reindex(bag_dir)  # again: nothing to do
