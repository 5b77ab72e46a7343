"""Decode the few CDR messages the analysis needs, straight from the recorded bytes.

Analysis reads tens of thousands of messages per bag; decoding them here, with numpy views
on the buffer and no rclpy, keeps ``shaped-control analyze`` fast and usable on a machine
without ROS. Layout: XCDR1 (the 4-byte encapsulation header, then fields aligned to their
size relative to the end of that header), little or big endian as the header says.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

from shaped_control.core.errors import BagError
from shaped_control.wire import NS_PER_S

_HEADER_SIZE = 4
_ENDIANNESS = {0x00: ">", 0x01: "<"}  # CDR_BE, CDR_LE (second byte of the header)
#: A leading stamp's reader by the header's second byte (the recorder reads one a message).
_STAMP_FROM = {kind: struct.Struct(order + "iI").unpack_from for kind, order in _ENDIANNESS.items()}


def leading_stamp_ns(data: bytes) -> int:
    """The stamp (ns) a message starts with (a Header or a Time), read straight from its CDR."""
    read = _STAMP_FROM.get(data[1]) if len(data) >= _HEADER_SIZE + 8 else None
    if read is None:
        raise BagError("message is not CDR or too short for a stamp")
    seconds, nanoseconds = read(data, _HEADER_SIZE)
    return seconds * NS_PER_S + nanoseconds


class StampedJoints(NamedTuple):
    """What the analysis takes from a JointState or a one-point JointTrajectory."""

    stamp_ns: int
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray  # JointTrajectory only (empty for JointState)
    effort: np.ndarray
    points: int = 1  # JointTrajectory: how many points it has (the first one is read)


class _Cursor:
    """Reads aligned CDR primitives from a buffer."""

    def __init__(self, data: bytes) -> None:
        if len(data) < _HEADER_SIZE or data[1] not in _ENDIANNESS:
            raise BagError("message is not CDR: bad encapsulation header")
        self.data = memoryview(data)
        self.order = _ENDIANNESS[data[1]]
        self.offset = _HEADER_SIZE

    def _align(self, size: int) -> None:
        body = self.offset - _HEADER_SIZE
        self.offset += (-body) % size

    def uint32(self) -> int:
        self._align(4)
        (value,) = struct.unpack_from(self.order + "I", self.data, self.offset)
        self.offset += 4
        return value

    def int32(self) -> int:
        self._align(4)
        (value,) = struct.unpack_from(self.order + "i", self.data, self.offset)
        self.offset += 4
        return value

    def string(self) -> str:
        length = self.uint32()
        raw = bytes(self.data[self.offset : self.offset + length])
        if length == 0 or len(raw) != length:
            raise BagError("message is truncated or not CDR: bad string")
        self.offset += length
        try:
            return raw[:-1].decode("utf-8")
        except UnicodeDecodeError:
            raise BagError(f"message has a string that is not UTF-8: {raw[:-1]!r}") from None

    def strings(self) -> tuple[str, ...]:
        return tuple(self.string() for _ in range(self.uint32()))

    def float64s(self) -> np.ndarray:
        count = self.uint32()  # an empty sequence is not aligned: nothing follows its length
        return self.fixed_float64s(count) if count else np.empty(0)

    def fixed_float64s(self, count: int) -> np.ndarray:
        """A fixed-size float64 array (no length prefix), as a Quaternion or a covariance."""
        self._align(8)
        end = self.offset + 8 * count
        if end > len(self.data):
            raise BagError("message is truncated or not CDR: array runs past the end")
        values = np.frombuffer(self.data, dtype=self.order + "f8", count=count, offset=self.offset)
        self.offset = end
        return values.astype(float)

    def stamp_ns(self) -> int:
        seconds = self.int32()
        return seconds * NS_PER_S + self.uint32()


def decode_joint_state(data: bytes) -> StampedJoints:
    """sensor_msgs/msg/JointState: header, name[], position[], velocity[], effort[]."""
    try:
        cursor = _Cursor(data)
        stamp = cursor.stamp_ns()
        cursor.string()  # frame_id
        names = cursor.strings()
        position, velocity, effort = cursor.float64s(), cursor.float64s(), cursor.float64s()
    except struct.error:
        raise BagError("JointState message is truncated") from None
    return StampedJoints(stamp, names, position, velocity, np.empty(0), effort)


def decode_joint_trajectory_point(data: bytes) -> StampedJoints:
    """trajectory_msgs/msg/JointTrajectory with one point: its header stamp and that point."""
    try:
        cursor = _Cursor(data)
        stamp = cursor.stamp_ns()
        cursor.string()  # frame_id
        names = cursor.strings()
        points = cursor.uint32()
        if points < 1:
            raise BagError("JointTrajectory message has no point")
        position, velocity = cursor.float64s(), cursor.float64s()
        acceleration, effort = cursor.float64s(), cursor.float64s()
    except struct.error:
        raise BagError("JointTrajectory message is truncated") from None
    return StampedJoints(stamp, names, position, velocity, acceleration, effort, points)


class StampedAcceleration(NamedTuple):
    """What identification takes from a sensor_msgs/Imu: its stamp and linear acceleration."""

    stamp_ns: int
    linear_acceleration: np.ndarray  # (3,) x, y, z in m/s^2


def decode_imu(data: bytes) -> StampedAcceleration:
    """sensor_msgs/msg/Imu: its stamp and linear acceleration.

    Layout: header, orientation (4), its covariance (9), angular velocity (3), its
    covariance (9), linear acceleration (3), its covariance (9).
    """
    try:
        cursor = _Cursor(data)
        stamp = cursor.stamp_ns()
        cursor.string()  # frame_id
        cursor.fixed_float64s(4 + 9 + 3 + 9)
        acceleration = cursor.fixed_float64s(3)
    except struct.error:
        raise BagError("Imu message is truncated") from None
    return StampedAcceleration(stamp, acceleration)
