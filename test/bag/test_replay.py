"""Replay over real DDS: timing scales with the rate, every message arrives, /clock ticks."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from bag_helpers import WAIT_S, make_message, ros_context, spin_until
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from shaped_control.bag import replay as replay_module
from shaped_control.bag.reader import open_bag
from shaped_control.bag.replay import Playback, ReplayOptions
from shaped_control.bag.writer import BagWriter
from shaped_control.core.errors import BagError, ConfigError
from shaped_control.nodes.qos import CLOCK_QOS
from shaped_control.nodes.replay import Replayer

pytestmark = pytest.mark.ros

STEPS = 100
PERIOD_NS = 10_000_000  # the bag spans 0.99 s
START_NS = 1_700_000_000 * 10**9


@pytest.fixture(scope="module")
def bag_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "run"
    with BagWriter(path) as writer:
        writer.add_topic("/plant/measured", "sensor_msgs/msg/JointState")
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for step in range(STEPS):
            log_ns = START_NS + step * PERIOD_NS
            for topic in ("/clock", "/plant/measured"):
                data = serialize_message(make_message(topic, step))
                writer.write(topic, data, log_ns, step * 1_000_000)
    return path


class Listener:
    """Raw subscriptions that note what arrives, and when."""

    def __init__(
        self, node: Node, topics: dict[str, type], qos: dict[str, QoSProfile] | None = None
    ) -> None:
        self.received: dict[str, list[tuple[float, bytes]]] = {t: [] for t in topics}
        for topic, message_type in topics.items():
            profile = (qos or {}).get(topic, QoSProfile(depth=1000))
            node.create_subscription(message_type, topic, self._callback(topic), profile, raw=True)

    def _callback(self, topic: str) -> Callable[[bytes], None]:
        return lambda data: self.received[topic].append((time.monotonic(), data))


def replay(
    bag_dir: Path,
    options: ReplayOptions,
    topics: dict[str, type],
    expect: dict[str, int],
    qos: dict[str, QoSProfile] | None = None,
) -> tuple[Listener, dict[str, int]]:
    """Replay in a thread until the listener has ``expect`` messages per topic."""
    with ros_context() as ctx:
        node = Node("listener", context=ctx)
        listener = Listener(node, topics, qos)
        replayer = Replayer(open_bag(bag_dir), options, context=ctx)
        executor = EventsExecutor(context=ctx)
        executor.add_node(node)
        counts: dict[str, int] = {}
        worker = threading.Thread(target=lambda: counts.update(replayer.play()))
        worker.start()
        done = spin_until(
            executor,
            lambda: all(len(listener.received[t]) >= n for t, n in expect.items()),
            WAIT_S,
        )
        replayer.stop()
        worker.join(WAIT_S)
        executor.shutdown()
        assert done, {t: len(r) for t, r in listener.received.items()}
    return listener, counts


def test_rate_two_sends_every_message_unchanged(bag_dir: Path) -> None:
    topics = {"/plant/measured": JointState, "/clock": Clock}
    for rate in (1.0, 2.0):
        options = ReplayOptions(rate=rate, wait_for_subscribers_s=WAIT_S)
        listener, counts = replay(bag_dir, options, topics, dict.fromkeys(topics, STEPS))
        assert counts == dict.fromkeys(topics, STEPS)
        for topic in topics:
            sent = [m.data for m in open_bag(bag_dir).messages([topic])]
            assert [data for _, data in listener.received[topic]] == sent


class StillClock:
    """A monotonic clock that moves only while the replayer waits: timing by its own count.

    Stands for both ``time.monotonic`` and the replayer's stop event (never set), so each
    message's release time is what the replayer scheduled, whatever the machine's load.
    """

    def __init__(self) -> None:
        self.now_s = 1000.0
        self.waits = 0

    def monotonic(self) -> float:
        return self.now_s

    def is_set(self) -> bool:
        return False

    def wait(self, timeout_s: float) -> bool:
        self.now_s += timeout_s
        self.waits += 1
        return False


@pytest.mark.parametrize(("rate", "queue"), [(1.0, None), (2.0, None), (0.5, None), (2.0, 1)])
def test_each_message_leaves_at_its_log_time_over_the_rate(bag_dir, rate, queue, monkeypatch):
    """Rate two takes half the time: the replayer releases message k at log_k / rate.

    Also with a read-ahead queue of one message: the reading thread keeps the timing.
    """
    clock = StillClock()
    monkeypatch.setattr(replay_module, "time", clock)
    sized = {} if queue is None else {"read_ahead_queue_size": queue}
    options = ReplayOptions(rate=rate, topics=("/plant/measured",), **sized)
    playback = Playback(open_bag(bag_dir), options, stop=clock)
    released = [
        (message.log_time_ns, clock.now_s - 1000.0)
        for message in playback._timed(playback._messages(), None)
    ]
    assert len(released) == STEPS
    for log_ns, at_s in released:
        assert at_s == pytest.approx((log_ns - START_NS) / 1e9 / rate, abs=1e-9)
    assert clock.waits >= STEPS - 1  # it waited for each message after the first


def test_replay_publishes_the_bag_time_on_clock(bag_dir: Path) -> None:
    options = ReplayOptions(rate=2.0, clock_hz=100.0, wait_for_subscribers_s=WAIT_S)
    topics = {"/plant/measured": JointState, "/clock": Clock}
    expect = {"/plant/measured": STEPS, "/clock": 20}
    # the generated /clock is best effort (ros2 bag play's): a reliable subscriber gets none
    listener, counts = replay(bag_dir, options, topics, expect, {"/clock": CLOCK_QOS})
    assert counts == {"/plant/measured": STEPS}
    clocks = [deserialize_message(d, Clock).clock for _, d in listener.received["/clock"]]
    times = [c.sec * 10**9 + c.nanosec for c in clocks]
    assert len(listener.received["/plant/measured"]) == STEPS
    assert times == sorted(times) and len(times) >= 20
    assert START_NS <= times[0] <= times[-1] <= START_NS + (STEPS - 1) * PERIOD_NS


def test_loop_start_offset_and_topic_choice(bag_dir: Path) -> None:
    options = ReplayOptions(
        rate=20.0, loop=True, topics=("/plant/measured",), start_offset_s=0.5,
        wait_for_subscribers_s=WAIT_S,
    )  # fmt: skip
    listener, _ = replay(
        bag_dir, options, {"/plant/measured": JointState}, {"/plant/measured": 120}
    )
    first = [d for _, d in listener.received["/plant/measured"][:50]]
    assert first == [m.data for m in open_bag(bag_dir).messages(["/plant/measured"])][50:]


def test_bad_options_are_refused() -> None:
    with pytest.raises(ConfigError, match="rate=0"):
        ReplayOptions(rate=0)
    for rate in (1e-300, 0.0099, 100.5, 1e300):
        with pytest.raises(ConfigError, match=r"expected 0.01 <= rate <= 100"):
            ReplayOptions(rate=rate)
    assert ReplayOptions(rate=0.01).rate == 0.01 and ReplayOptions(rate=100).rate == 100
    with pytest.raises(ConfigError, match=r"clock_hz=1000000.0 is out of range"):
        ReplayOptions(clock_hz=1e6)


def test_a_start_offset_past_the_end_is_refused(bag_dir: Path) -> None:
    with (
        ros_context() as ctx,
        pytest.raises(BagError, match=r"start_offset_s=1e\+300 is past the end of bag .*0\.990 s"),
    ):
        Replayer(open_bag(bag_dir), ReplayOptions(start_offset_s=1e300), context=ctx)


@pytest.mark.slow
def test_replay_executable(bag_dir: Path) -> None:
    with ros_context() as ctx:
        node = Node("listener", context=ctx)
        listener = Listener(node, {"/plant/measured": JointState})
        executor = EventsExecutor(context=ctx)
        executor.add_node(node)
        command = [
            sys.executable, "-m", "shaped_control.nodes.replay", str(bag_dir),
            "--rate", "4", "--topics", "/plant/measured", "--wait-for-subscribers", str(WAIT_S),
        ]  # fmt: skip
        process = subprocess.Popen(command, env=dict(os.environ), stdout=subprocess.PIPE, text=True)
        spin_until(executor, lambda: len(listener.received["/plant/measured"]) >= STEPS, WAIT_S)
        output, _ = process.communicate(timeout=WAIT_S)
        executor.shutdown()
    assert process.returncode == 0
    assert "replayed 100 messages: /plant/measured=100" in output
    assert len(listener.received["/plant/measured"]) == STEPS


def test_replay_executable_reports_a_missing_bag(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "shaped_control.nodes.replay", str(tmp_path / "nope")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2
    assert result.stderr.startswith("error: bag ") and "does not exist" in result.stderr


# -- the options of ros2 bag play ----------------------------------------------------------


def test_exclude_topics_and_remap_publish_what_was_asked_under_the_new_name(bag_dir: Path) -> None:
    options = ReplayOptions(
        rate=4.0, exclude_topics=("/clock",), remap=(("/plant/measured", "/replayed/measured"),),
        wait_for_subscribers_s=WAIT_S,
    )  # fmt: skip
    topics = {"/replayed/measured": JointState, "/plant/measured": JointState, "/clock": Clock}
    listener, counts = replay(bag_dir, options, topics, {"/replayed/measured": STEPS})
    assert counts == {"/plant/measured": STEPS}
    sent = [m.data for m in open_bag(bag_dir).messages(["/plant/measured"])]
    assert [data for _, data in listener.received["/replayed/measured"]] == sent
    assert listener.received["/plant/measured"] == [] and listener.received["/clock"] == []


def test_a_read_ahead_queue_of_one_keeps_every_message_and_the_timing(bag_dir: Path) -> None:
    options = ReplayOptions(rate=2.0, read_ahead_queue_size=1, wait_for_subscribers_s=WAIT_S)
    topics = {"/plant/measured": JointState, "/clock": Clock}
    listener, counts = replay(bag_dir, options, topics, dict.fromkeys(topics, STEPS))
    assert counts == dict.fromkeys(topics, STEPS)
    sent = [m.data for m in open_bag(bag_dir).messages(["/plant/measured"])]
    assert [data for _, data in listener.received["/plant/measured"]] == sent
    # its timing: test_each_message_leaves_at_its_log_time_over_the_rate[2.0-1]


def test_bad_ros2_bag_play_options_are_refused(bag_dir: Path) -> None:
    with pytest.raises(ConfigError, match=r"read_ahead_queue_size=0 is out of range"):
        ReplayOptions(read_ahead_queue_size=0)
    with pytest.raises(ConfigError, match=r"--remap gives several topics the name /x"):
        ReplayOptions(remap=(("/a", "/x"), ("/b", "/x")))
    with pytest.raises(ConfigError, match=r"topic 'plant' is not a topic name"):
        ReplayOptions(exclude_topics=("plant",))
    refused = {
        ReplayOptions(exclude_topics=("/nope",)): r"topics \['/nope'\] are not in bag",
        ReplayOptions(topics=("/clock",), remap=(("/plant/measured", "/m"),)): (
            r"--remap /plant/measured:=/m: /plant/measured is not among the replayed topics"
        ),
        ReplayOptions(remap=(("/plant/measured", "/clock"),)): (
            r"--remap publishes onto /clock, which is replayed too"
        ),
    }
    for options, message in refused.items():
        with ros_context() as ctx, pytest.raises(BagError, match=message):
            Replayer(open_bag(bag_dir), options, context=ctx)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["--remap", "/plant/measured"],
            "error: --remap '/plant/measured' is not a remapping: expected OLD:=NEW",
        ),
        (["-m", "/plant/measured:=bad name"], "error: --remap 'bad name' is not a topic name"),
        (["--read-ahead-queue-size", "0"], "error: read_ahead_queue_size=0 is out of range"),
        (["--exclude-topics", "/nope"], "error: topics ['/nope'] are not in bag"),
    ],
)
@pytest.mark.slow
def test_the_executable_refuses_bad_ros2_bag_play_options_in_one_line(bag_dir, argv, message):
    command = [sys.executable, "-m", "shaped_control.nodes.replay", str(bag_dir), *argv]
    done = subprocess.run(command, capture_output=True, text=True, timeout=WAIT_S, check=False)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(message) and done.stderr.count("\n") == 1, done.stderr


@pytest.mark.slow
def test_the_executable_takes_ros2_bag_play_spellings(bag_dir: Path) -> None:
    with ros_context() as ctx:
        node = Node("listener", context=ctx)
        listener = Listener(node, {"/other": JointState})
        executor = EventsExecutor(context=ctx)
        executor.add_node(node)
        command = [
            sys.executable, "-m", "shaped_control.nodes.replay", str(bag_dir), "-r", "4",
            "-m", "/plant/measured:=/other", "--exclude-topics", "/clock",
            "--read-ahead-queue-size", "10", "--wait-for-subscribers", str(WAIT_S),
        ]  # fmt: skip
        process = subprocess.Popen(command, env=dict(os.environ), stdout=subprocess.PIPE, text=True)
        spin_until(executor, lambda: len(listener.received["/other"]) >= STEPS, WAIT_S)
        output, _ = process.communicate(timeout=WAIT_S)
        executor.shutdown()
    assert process.returncode == 0
    assert "replayed 100 messages: /plant/measured (as /other)=100" in output
    assert len(listener.received["/other"]) == STEPS
