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
