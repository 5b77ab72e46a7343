"""The recorder loses nothing it could have kept, and says so when it cannot.

Each test runs the real executables as processes over DDS and reads their bags with
rosbags: a recorder started before the graph holds every step from step 0; a full disk
stops the recording, not the control run, and leaves a finished, readable bag; a burst
that DDS cannot deliver is counted message by message; bad recorder parameters are one
line and exit status 2.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from node_helpers import WAIT_S
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from shaped_control.bag.reader import open_bag
from shaped_control.nodes.recorder import RECORDER_INFO

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
#: Topics of the loop: one message per step, stamped t_k = k ms.
STEPPED = ("/clock", "/reference/raw", "/reference/shaped", "/plant/measured", "/plant/truth")


@pytest.fixture(autouse=True)
def this_checkout(monkeypatch: pytest.MonkeyPatch) -> None:
    """The child processes run this checkout's code."""
    monkeypatch.setenv("PYTHONPATH", str(ROOT))
    monkeypatch.setenv("PYTHONUNBUFFERED", "1")


def start_recorder(output_dir: Path, *params: str) -> subprocess.Popen[str]:
    command = [sys.executable, "-m", "shaped_control.nodes.recorder", "--ros-args"]
    for param in (f"output_dir:={output_dir}", "run_name:=bag", *params):
        command += ["-p", param]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_for_line(process: subprocess.Popen[str], text: str, timeout_s: float) -> str:
    """Read the process's output until a line holds ``text``; return what was read."""
    seen = []
    deadline = time.monotonic() + timeout_s
    assert process.stdout is not None
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        assert line, "".join(seen)  # the process ended
        seen.append(line)
        if text in line:
            return "".join(seen)
    raise AssertionError("".join(seen))


def stop(process: subprocess.Popen[str]) -> str:
    process.send_signal(signal.SIGINT)
    output, _ = process.communicate(timeout=WAIT_S)
    assert process.returncode == 0, output
    return output


def stamps_by_topic(bag: Path) -> dict[str, list[int]]:
    """The header stamps (ns) of every message, per topic, read by rosbags."""
    stamps: dict[str, list[int]] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for connection, _, data in reader.messages():
            message = reader.deserialize(data, connection.msgtype)
            stamp = message.clock if connection.topic == "/clock" else message.header.stamp
            stamps.setdefault(connection.topic, []).append(stamp.sec * 10**9 + stamp.nanosec)
    return stamps


def assert_every_step_from_zero(bag: Path, steps: int) -> None:
    """Every step from step 0 is in the bag, or counted lost in it (what DDS reported).

    A recorder of its own process can fall behind a lockstep graph on a loaded machine,
    and DDS then drops from its queue: the test holds the count honest, not the machine
    fast. Step 0 is recorded whatever the load: the queue is empty when the run starts.
    """
    stamps = stamps_by_topic(bag)
    lost = json.loads(open_bag(bag).metadata()[RECORDER_INFO]["lost"])
    for topic in (*STEPPED, "/plant/effort"):
        got = sorted(stamps[topic])
        # the plant also publishes the state after the last step, and the chain answers it
        assert len(got) + lost.get(topic, 0) in (steps, steps + 1), (topic, len(got), lost)
        assert got[0] == 0 and len(set(got)) == len(got), topic
        assert all(stamp % 1_000_000 == 0 for stamp in got), f"{topic} is off the step grid"
        if not lost.get(topic):
            assert got == [k * 1_000_000 for k in range(len(got))], f"{topic} has gaps"
    assert len(stamps["/plant/truth"]) + lost.get("/plant/truth", 0) == steps


def test_a_recorder_started_before_the_graph_holds_every_step_from_step_0(tmp_path):
    recorder = start_recorder(tmp_path)
    try:
        wait_for_line(recorder, "recording to", WAIT_S)
        graph = subprocess.run(
            [sys.executable, "-m", "shaped_control.nodes.graph", "--wait-for-recorder",
             "--ros-args", "-p", "plant:duration_s:=1.5"],
            check=False, capture_output=True, text=True, timeout=WAIT_S,
        )  # fmt: skip
        assert graph.returncode == 0, graph.stderr
        assert graph.stdout.startswith("1500 steps to t=1.499 s"), graph.stdout
        time.sleep(1.0)  # the last messages reach the recorder
        log = stop(recorder)
    finally:
        recorder.kill()
    assert_every_step_from_zero(tmp_path / "bag", 1500)
    # a loss, if a loaded machine made one, is said in the log as in the bag
    lost = json.loads(open_bag(tmp_path / "bag").metadata()[RECORDER_INFO]["lost"])
    assert ("the bag is incomplete" in log) == any(lost.values()), log


def test_a_full_disk_stops_the_recording_not_the_run(tmp_path):
    """A file size limit (as a full disk) strikes mid-run: the run ends normally."""
    limited = (
        "import resource, signal, sys\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (1_500_000, resource.RLIM_INFINITY))\n"
        "from shaped_control.nodes.graph import main\n"
        "sys.exit(main(sys.argv))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", limited, "--record", str(tmp_path), "--ros-args",
         "-p", "plant:duration_s:=4.0", "-p", "recorder:run_name:=bag"],
        check=False, capture_output=True, text=True, timeout=WAIT_S,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    # the controller ran to the end; the summary says what the bag lacks
    assert done.stdout.startswith("4000 steps to t=3.999 s"), done.stdout
    assert "the bag is incomplete: recording stopped (cannot write " in done.stdout
    assert "File too large" in done.stdout
    errors = [line for line in done.stderr.splitlines() if "[ERROR]" in line]
    assert len(errors) == 1 and "recording stopped: cannot write" in errors[0], done.stderr
    bag = tmp_path / "bag"
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    ours = open_bag(bag)
    assert not ours.truncated  # finished: a summary, indexed
    record = ours.metadata()[RECORDER_INFO]
    assert "File too large" in record["write_failure"]
    assert int(record["not_written"]) > 0
    stamps = stamps_by_topic(bag)
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
    }
    assert counts == {topic: len(stamps.get(topic, ())) for topic in counts}  # empty ones too
    assert set(stamps) <= set(counts)
    assert info["message_count"] == sum(counts.values())
    truth = stamps["/plant/truth"]
    # a prefix of the run, every step of it: the chunks that reached the disk
    assert 100 < len(truth) < 4000
    assert truth == [k * 1_000_000 for k in range(len(truth))]


def test_a_burst_beyond_the_publishers_depth_is_counted_message_by_message(tmp_path):
    """20,000 reliable messages at depth 1000: each is in the bag or counted lost."""
    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.context import Context
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from shaped_control.nodes.spin import make_executor

    sent = 20_000
    recorder = start_recorder(tmp_path, "topics:=[/burst]")
    context = Context()
    rclpy.init(context=context)
    try:
        wait_for_line(recorder, "recording to", WAIT_S)
        node = Node("burst", context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        publisher = node.create_publisher(Clock, "/burst", qos)
        executor = make_executor(context)
        executor.add_node(node)
        deadline = time.monotonic() + WAIT_S
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert publisher.get_subscription_count() == 1
        for step in range(sent):
            publisher.publish(Clock(clock=Time(sec=step // 1000, nanosec=step % 1000 * 10**6)))
        publisher.wait_for_all_acked(Duration(seconds=WAIT_S))
        time.sleep(1.0)
        log = stop(recorder)
        executor.shutdown()
        node.destroy_node()
    finally:
        recorder.kill()
        rclpy.try_shutdown(context=context)
    bag = open_bag(tmp_path / "bag")
    recorded = bag.topics()["/burst"].count
    lost = json.loads(bag.metadata()[RECORDER_INFO]["lost"]).get("/burst", 0)
    print(f"\nburst of {sent}: {recorded} recorded, {lost} reported lost")
    assert recorded + lost == sent, log
    stamps = np.array([m.publish_time_ns for m in bag.messages(["/burst"])])
    assert len(np.unique(stamps)) == recorded  # no message twice
    if lost:
        assert f"the bag is incomplete: {lost} messages lost before the recorder" in log


@pytest.mark.parametrize(
    ("param", "message"),
    [
        ("run_name:=../escape", "recorder.run_name='../escape' is not a plain name"),
        ("run_name:=a/b", "recorder.run_name='a/b' is not a plain name"),
        ("split_size_mb:=0.001", "split_size_mb=0.001 is out of range for recorder"),
        ("split_duration_s:=0.01", "split_duration_s=0.01 is out of range for recorder"),
        ("queue_depth:=1.5", "recorder.queue_depth=1.5 is not an integer"),
        ("queue_depth:=.inf", "recorder.queue_depth=inf is not an integer"),
        ("output_dir:=5", "recorder.output_dir=5 is not a string"),
        ("flush_period_s:=fast", "recorder.flush_period_s='fast' is not a number"),
        ("topics:=[1,2]", "recorder.topics=[1, 2] is not a list of topic names"),
    ],
)
def test_bad_recorder_parameters_are_one_line_and_exit_2(tmp_path, param, message):
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control.nodes.recorder", "--ros-args",
         "-p", f"output_dir:={tmp_path}", "-p", param],
        check=False, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("error: ") and message in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not (tmp_path.parent / "escape").exists()
