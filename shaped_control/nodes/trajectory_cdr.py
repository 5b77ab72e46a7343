"""A JointTrajectory as CDR bytes and back, with numpy: the command shaper's wire format.

rclpy turns a received JointTrajectory of 1,000 points into 1,000 Python point objects
(tens of milliseconds here) and builds as many to send one; the command shaper instead
takes and publishes the serialised bytes (``raw=True``, ``publish(bytes)``), read and
written here. XCDR1 little endian, as Fast DDS and every CDR reader use it: each
``float64[]`` is a uint32 count aligned to 4 and, when not empty, its values aligned to
8 (relative to the payload after the 4-byte encapsulation header). The bytes written are
what ``rclpy.serialization.deserialize_message`` reads into the same message.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from shaped_control.core.trajectory_shaping import require_point_count

_HEADER = b"\x00\x01\x00\x00"  # CDR_LE, no options
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
NS_PER_S = 1_000_000_000


class MalformedBytesError(ValueError):
    """Bytes that are not a little-endian CDR JointTrajectory."""


#: time_from_start (ns) of each point, and its positions, velocities and accelerations:
#: arrays (n, length) when every point has the first one's lengths, else a list of rows.
Points = tuple[list[int], Any, Any, Any]


class TrajectoryFields(NamedTuple):
    """What the command shaper reads of a JointTrajectory: header, names and points."""

    stamp_ns: int
    frame_id: str
    joint_names: list[str]
    points: Points


class _Reader:
    """A cursor over the payload (the bytes after the encapsulation header)."""

    def __init__(self, data: bytes) -> None:
        if len(data) < 4 or data[:2] != _HEADER[:2]:
            raise MalformedBytesError("not little-endian CDR")
        self.data = memoryview(data)[4:]
        self.offset = 0
        self.doubles = np.frombuffer(self.data[: len(self.data) // 8 * 8], dtype="<f8")

    def align(self, size: int) -> None:
        self.offset += -self.offset % size

    def u32(self) -> int:
        self.align(4)
        (value,) = _U32.unpack_from(self.data, self.offset)
        self.offset += 4
        return value

    def stamp(self) -> int:
        self.align(4)
        sec, nanosec = _STAMP.unpack_from(self.data, self.offset)
        self.offset += 8
        return sec * NS_PER_S + nanosec

    def string(self) -> str:
        size = self.u32()
        end = self.offset + size
        if size == 0 or end > len(self.data) or self.data[end - 1] != 0:
            raise MalformedBytesError("a string without its terminating NUL")
        text = bytes(self.data[self.offset : end - 1]).decode("utf-8")
        self.offset = end
        return text

    def float64s(self) -> np.ndarray:
        count = self.u32()
        if count == 0:
            return self.doubles[:0]
        self.align(8)
        start = self.offset // 8
        if start + count > len(self.doubles):
            raise MalformedBytesError("a float64[] past the end")
        self.offset += 8 * count
        return self.doubles[start : start + count]


def decode_trajectory(data: bytes, max_points: int) -> TrajectoryFields:
    """The header, joint names and points of a JointTrajectory's CDR bytes.

    Points that all carry the first one's field lengths (the usual case) are read at once
    with numpy; others one by one. Raises MalformedBytesError if the bytes are not a
    JointTrajectory (truncated, big endian, a bad string), and CommandError (core) for
    more than ``max_points`` points, before reading them.
    """
    reader = _Reader(data)
    try:
        stamp_ns = reader.stamp()
        frame_id = reader.string()
        names = [reader.string() for _ in range(reader.u32())]
        count = reader.u32()
        require_point_count(max(count, 1), max_points)
        if count > len(reader.data):  # a point takes at least 20 bytes: a lie about the count
            raise MalformedBytesError(f"{count} points in {len(reader.data)} bytes")
        points = _uniform_points(reader, count) or _points_one_by_one(reader, count)
    except (struct.error, UnicodeDecodeError) as error:
        raise MalformedBytesError(str(error)) from None
    return TrajectoryFields(stamp_ns, frame_id, names, points)


#: The four float64[] of a point: positions, velocities, accelerations, effort.
_FIELDS = 4


def _points_one_by_one(reader: _Reader, count: int) -> Points:
    """Every point read field by field (any lengths)."""
    times: list[int] = []
    fields: tuple[list, list, list] = ([], [], [])
    for _ in range(count):
        for values in fields:
            values.append(reader.float64s())
        reader.float64s()  # effort: not shaped
        times.append(reader.stamp())
    return times, *fields


def _layout(start: int, counts: Sequence[int]) -> tuple[list[int], list[int], int, int]:
    """A point starting at ``start`` (mod 8): offsets of its counts, values and time; size."""
    cursor, count_at, values_at = start, [], []
    for count in counts:
        cursor += -cursor % 4
        count_at.append(cursor - start)
        cursor += 4
        if count:
            cursor += -cursor % 8
        values_at.append(cursor - start)
        cursor += 8 * count
    cursor += -cursor % 4
    return count_at, values_at, cursor - start, cursor + 8 - start


def _uniform_points(reader: _Reader, count: int) -> Points | None:
    """Every point at once when all carry the first one's lengths (None otherwise)."""
    if count == 0:
        return [], [], [], []
    first = reader.offset
    counts = [reader.float64s().size for _ in range(_FIELDS)]
    reader.offset = first
    layouts = {parity: _layout(parity, counts) for parity in (0, 4)}
    sizes = {parity: layouts[parity][3] for parity in (0, 4)}
    # the parity of a point's start follows from the one before: a cycle of 1 or 2 from
    # the second point on
    parities = [first % 8]
    while len(parities) < min(count, 3):
        parities.append((parities[-1] + sizes[parities[-1]]) % 8)
    if count > 3:
        parities += (parities[1:3] * (count // 2))[: count - 3]
    lengths = np.where(np.array(parities) == 0, sizes[0], sizes[4])
    ends = first + np.cumsum(lengths)
    starts = ends - lengths
    offset = int(ends[-1])
    if offset > len(reader.data):
        return None
    words = np.frombuffer(reader.data[: len(reader.data) // 4 * 4], dtype="<u4")
    even = starts % 8 == 0

    def at(part: int, field: int = 0) -> np.ndarray:
        """Where ``part`` (0: a count, 1: values, 2: the time) of every point is."""
        low, high = (layouts[p][part] for p in (0, 4))
        if part == 2:
            return starts + np.where(even, low, high)
        return starts + np.where(even, low[field], high[field])

    for field, expected in enumerate(counts):
        if np.any(words[at(0, field) // 4] != expected):
            return None
    time_at = at(2) // 4
    times = words[time_at].view("<i4").astype(np.int64) * NS_PER_S + words[time_at + 1]
    fields = []
    for field in range(3):
        index = at(1, field)[:, None] // 8 + np.arange(counts[field])
        fields.append(reader.doubles[index])
    reader.offset = offset
    return times.tolist(), *fields


def _string(text: str) -> bytes:
    """A CDR string at a 4-aligned offset: count, the bytes, NUL, padding to 4."""
    raw = text.encode("utf-8") + b"\x00"
    return _U32.pack(len(raw)) + raw + bytes(-len(raw) % 4)


def _point_dtype(joints: int, aligned: bool) -> np.dtype:
    """One point with three float64[J] and an empty effort, starting at 0 (True) or 4 mod 8."""
    vector = ("<f8", (joints,))
    fields: list[tuple] = [("n_p", "<u4")]
    if aligned:
        fields.append(("pad_p", "<u4"))
    fields += [("p", vector), ("n_v", "<u4"), ("pad_v", "<u4"), ("v", vector)]
    fields += [("n_a", "<u4"), ("pad_a", "<u4"), ("a", vector)]
    fields += [("n_e", "<u4"), ("sec", "<i4"), ("nanosec", "<u4")]
    return np.dtype(fields)


def encode_trajectory(
    stamp_ns: int,
    frame_id: str,
    joint_names: Sequence[str],
    times_ns: np.ndarray,
    values: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> bytes:
    """A JointTrajectory's CDR bytes: points with positions, velocities, accelerations (m, J)."""
    count, joints = values[0].shape
    head = bytearray(_HEADER)
    head += _STAMP.pack(*divmod(stamp_ns, NS_PER_S))
    head += _string(frame_id)
    head += _U32.pack(len(joint_names))
    for name in joint_names:
        head += _string(name)
    head += _U32.pack(count)
    first_aligned = (len(head) - len(_HEADER)) % 8 == 0
    parts = [bytes(head)]
    start = 0
    if first_aligned and count:  # the first point starts at 0 mod 8, every later one at 4
        parts.append(_points(_point_dtype(joints, True), times_ns, values, 0, 1))
        start = 1
    parts.append(_points(_point_dtype(joints, False), times_ns, values, start, count))
    return b"".join(parts)


def _points(
    dtype: np.dtype,
    times_ns: np.ndarray,
    values: tuple[np.ndarray, np.ndarray, np.ndarray],
    start: int,
    stop: int,
) -> bytes:
    """Points ``start`` to ``stop`` laid out by ``dtype``."""
    block = np.zeros(stop - start, dtype=dtype)
    joints = values[0].shape[1]
    for name, array in zip(("p", "v", "a"), values, strict=True):
        block["n_" + name] = joints
        block[name] = array[start:stop]
    seconds, nanoseconds = np.divmod(np.asarray(times_ns[start:stop]), NS_PER_S)
    block["sec"], block["nanosec"] = seconds, nanoseconds
    return block.tobytes()


__all__ = ["MalformedBytesError", "TrajectoryFields", "decode_trajectory", "encode_trajectory"]
