"""Replay's ROS-free part (bag.replay.Playback): what is handed on, under which name, in order."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from shaped_control.bag.reader import open_bag
from shaped_control.bag.replay import ClockTicker, Playback, ReplayOptions
from shaped_control.bag.writer import BagWriter

STEPS = 50
PERIOD_NS = 10_000_000  # the bag spans 0.49 s; rate 100 hands it on in about 5 ms
START_NS = 1_700_000_000 * 10**9
TOPICS = {"/clock": "rosgraph_msgs/msg/Clock", "/plant/measured": "sensor_msgs/msg/JointState"}


@pytest.fixture(scope="module")
def bag_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("playback") / "run"
    with BagWriter(path) as writer:
        for topic, type_name in TOPICS.items():
            writer.add_topic(topic, type_name)
        for step in range(STEPS):
            for topic in TOPICS:
                writer.write(topic, f"{topic} {step}".encode(), START_NS + step * PERIOD_NS, step)
    return path


def _play(bag_dir: Path, ticker: ClockTicker | None = None, **options: object):
    playback = Playback(open_bag(bag_dir), ReplayOptions(rate=100.0, **options))
    handed: list[tuple[str, bytes]] = []
    counts = playback.run(lambda topic, data: handed.append((topic, data)), ticker)
    return playback, handed, counts


def test_every_message_is_handed_on_once_in_log_time_order(bag_dir: Path) -> None:
    _, handed, counts = _play(bag_dir)
    assert counts == dict.fromkeys(TOPICS, STEPS)
    expected = [(m.topic, m.data) for m in open_bag(bag_dir).messages(TOPICS)]
    assert handed == expected


def test_a_start_offset_skips_the_bag_time_before_it(bag_dir: Path) -> None:
    _, handed, _ = _play(bag_dir, topics=("/plant/measured",), start_offset_s=0.2)
    assert handed[0] == ("/plant/measured", b"/plant/measured 20")
    assert len(handed) == STEPS - 20


def test_with_a_clock_the_recorded_clock_is_left_out_and_the_bag_time_ticks(bag_dir: Path) -> None:
    times: list[int] = []
    playback, handed, counts = _play(bag_dir, ClockTicker(times.append, 0.0), clock_hz=1000.0)
    assert playback.skips_recorded_clock and counts == {"/plant/measured": STEPS}
    assert {topic for topic, _ in handed} == {"/plant/measured"}
    assert times and times == sorted(times)
    assert times[0] >= START_NS and times[-1] <= START_NS + (STEPS - 1) * PERIOD_NS


def test_remapped_names_and_a_stop_from_the_consumer(bag_dir: Path) -> None:
    stop = threading.Event()
    options = ReplayOptions(rate=100.0, loop=True, remap=(("/plant/measured", "/m"),))
    playback = Playback(open_bag(bag_dir), options, stop)
    assert playback.names == {"/clock": "/clock", "/plant/measured": "/m"}
    handed: list[str] = []

    def publish(topic: str, _: bytes) -> None:
        handed.append(topic)
        if len(handed) == 3 * STEPS:  # one and a half loops
            playback.stop()

    counts = playback.run(publish)
    assert sum(counts.values()) == len(handed) == 3 * STEPS and stop.is_set()
