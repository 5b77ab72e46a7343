"""A write the disk refuses: the writer stops, keeps what it held, and finishes the bag.

The disk is full for real in a child process (a file size limit, as a user without root
can set) and simulated here by a file that raises ENOSPC past a byte budget. Either way
the bag must be finished (summary, metadata.yaml) and read the same by rosbags and by our
reader, holding a prefix of what was written.
"""

from __future__ import annotations

import errno
import io
import subprocess
import sys
from collections.abc import Iterator
from contextlib import suppress
from pathlib import Path

import pytest
import yaml
from rosbags.rosbag2 import Reader

from shaped_control.bag.reader import open_bag
from shaped_control.bag.writer import BagWriteError, BagWriter

CLOCK = "rosgraph_msgs/msg/Clock"
ROOT = Path(__file__).resolve().parents[2]


def clock_cdr(step: int) -> bytes:
    """A little-endian CDR Clock message at step ``step`` (ms)."""
    sec, ms = divmod(step, 1000)
    return b"\x00\x01\x00\x00" + sec.to_bytes(4, "little") + (ms * 10**6).to_bytes(4, "little")


class _FullDisk(io.RawIOBase):
    """A file that takes ``budget`` bytes, then raises ENOSPC (a partial write first)."""

    def __init__(self, raw: io.FileIO, budget: int) -> None:
        self._raw = raw
        self._budget = budget

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def tell(self) -> int:
        return self._raw.tell()

    def seek(self, offset: int, whence: int = 0) -> int:
        return self._raw.seek(offset, whence)

    def fileno(self) -> int:
        return self._raw.fileno()

    def write(self, data) -> int:  # type: ignore[override]
        room = self._budget - self._raw.tell()
        if room <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        return self._raw.write(bytes(data[:room]))

    def close(self) -> None:
        self._raw.close()
        super().close()


def write_until_full(bag_dir: Path, steps: int) -> tuple[BagWriter, int]:
    """Write ``steps`` Clock messages, in chunks of 4 kB; return the writer and what it took."""
    writer = BagWriter(bag_dir, chunk_size_bytes=4096)
    writer.add_topic("/clock", CLOCK)
    taken = 0
    with pytest.raises(BagWriteError, match="No space left on device"):
        for step in range(steps):
            writer.write("/clock", clock_cdr(step), step, step * 10**6)
            taken += 1
    return writer, taken


def assert_finished_prefix(bag_dir: Path, at_most: int) -> int:
    """The bag is finished and holds steps 0..n-1 (n <= at_most); return n."""
    info = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    ours = open_bag(bag_dir)
    assert not ours.truncated
    stamps = [m.publish_time_ns for m in ours.messages(["/clock"])]
    held = len(stamps)
    assert 0 < held <= at_most
    assert stamps == [k * 10**6 for k in range(held)]
    assert info["message_count"] == held
    with Reader(bag_dir) as reader:
        assert reader.message_count == held
        assert sum(1 for _ in reader.messages()) == held
    return held


def test_a_full_disk_leaves_a_finished_bag_of_what_reached_it(tmp_path, monkeypatch):
    real_open = Path.open

    def full_disk_open(self: Path, mode: str = "r", *args, **kwargs):
        if mode == "xb" and self.suffix == ".mcap":
            return io.BufferedWriter(_FullDisk(io.FileIO(self, "xb"), budget=40_000))
        return real_open(self, mode, *args, **kwargs)

    monkeypatch.setattr(Path, "open", full_disk_open)
    writer, taken = write_until_full(tmp_path / "bag", 100_000)
    assert writer.failed and "No space left on device" in (writer.failure or "")
    with pytest.raises(BagWriteError):  # and it stays stopped
        writer.write("/clock", clock_cdr(taken), taken, taken * 10**6)
    writer.add_metadata("shaped_control.recorder", {"write_failure": writer.failure or ""})
    held = writer.counts["/clock"]
    writer.close()
    assert held < taken  # the chunk that did not fit is not counted
    assert held + writer.not_written == taken + 2  # the failed write and the one after
    assert assert_finished_prefix(tmp_path / "bag", taken) == held
    record = open_bag(tmp_path / "bag").metadata()["shaped_control.recorder"]
    assert "No space left on device" in record["write_failure"]


def test_a_file_size_limit_in_a_child_process_leaves_a_finished_bag(tmp_path):
    script = (
        "import resource, signal, sys\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "from shaped_control.bag.writer import BagWriteError, BagWriter\n"
        "writer = BagWriter(sys.argv[1], chunk_size_bytes=65536, compression='zstd')\n"
        "writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (150_000, resource.RLIM_INFINITY))\n"
        "try:\n"
        "    for step in range(2_000_000):\n"
        "        sec, ms = divmod(step, 1000)\n"
        "        data = b'\\0\\1\\0\\0' + sec.to_bytes(4, 'little') + (ms * 10**6).to_bytes(4, 'little')\n"
        "        writer.write('/clock', data, step, step * 10**6)\n"
        "except BagWriteError as error:\n"
        "    print(error)\n"
        "writer.close()\n"
        "print(writer.counts['/clock'])\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, str(tmp_path / "bag")],
        check=False, capture_output=True, text=True, timeout=120, cwd=ROOT,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    failure, held = done.stdout.splitlines()
    assert failure.startswith("cannot write ") and failure.endswith("File too large"), failure
    assert (tmp_path / "bag" / "bag_0.mcap").stat().st_size <= 150_000
    assert assert_finished_prefix(tmp_path / "bag", 2_000_000) == int(held)


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 2 MB tmpfs: a disk that really fills (root may mount one; else the test is skipped)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(disk)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    if mounted.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def test_on_a_full_tmpfs_the_bag_and_the_count_of_the_rest_are_every_message(small_disk):
    writer = BagWriter(small_disk / "bag")  # chunks of 1 MB: one in memory when it fills
    writer.add_topic("/clock", CLOCK)
    given = 0
    for step in range(400_000):
        with suppress(BagWriteError):
            writer.write("/clock", clock_cdr(step), step, step * 10**6)
        given += 1
    writer.close()
    held = assert_finished_prefix(small_disk / "bag", given)
    print(
        f"\n2 MB tmpfs: {given} given, {held} in the bag, {writer.not_written} counted not written"
    )
    assert held + writer.not_written == given
    assert writer.not_written > 0


@pytest.mark.ros
def test_a_recorder_on_a_full_tmpfs_counts_every_message_it_does_not_hold(small_disk):
    """Published = in the bag + not_written + lost, message by message (issue 21)."""
    import json

    from bag_helpers import ros_context, spin_until
    from builtin_interfaces.msg import Time
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from shaped_control.nodes.recorder import RECORDER_INFO, Recorder

    sent = 120_000
    with ros_context() as ctx:
        source = Node("source", context=ctx)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        publisher = source.create_publisher(Clock, "/burst", qos)
        values = {"output_dir": str(small_disk), "run_name": "bag", "topics": ["/burst"]}
        recorder = Recorder(
            context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]
        )
        executor = EventsExecutor(context=ctx)
        executor.add_node(source)
        executor.add_node(recorder)
        assert spin_until(executor, lambda: publisher.get_subscription_count() > 0, 10.0)

        def accounted() -> int:
            recorder._count_lost()
            return (
                sum(recorder.counts.values()) + recorder.not_written + sum(recorder.lost.values())
            )

        for step in range(sent):
            publisher.publish(Clock(clock=Time(sec=step // 1000, nanosec=step % 1000 * 10**6)))
            executor.spin_once(timeout_sec=0)
        assert spin_until(executor, lambda: accounted() >= sent, 30.0), accounted()
        recorder.destroy_node()
        source.destroy_node()
        executor.shutdown()
    assert recorder.failure is not None and "No space left on device" in recorder.failure
    with Reader(small_disk / "bag") as reader:
        held = sum(1 for _ in reader.messages())
    record = open_bag(small_disk / "bag").metadata()[RECORDER_INFO]
    not_written, lost = int(record["not_written"]), sum(json.loads(record["lost"]).values())
    print(f"\n{sent} published: {held} in the bag, {not_written} not written, {lost} lost")
    assert held + not_written + lost == sent
