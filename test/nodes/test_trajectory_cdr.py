"""nodes/trajectory_cdr: a JointTrajectory's CDR bytes written and read as rclpy does."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_control.core.joint_shapers import CommandError
from shaped_control.nodes.trajectory_cdr import (
    MalformedBytesError,
    decode_trajectory,
    encode_trajectory,
)


@pytest.mark.parametrize("frame_id", ["", "base", "base_link_x"])
@pytest.mark.parametrize("joints", [1, 2, 3, 6])
@pytest.mark.parametrize("count", [1, 2, 3, 4, 7])
def test_written_bytes_are_read_by_rclpy_and_read_back(frame_id, joints, count):
    rng = np.random.default_rng(joints * 10 + count)
    values = tuple(rng.normal(size=(count, joints)) for _ in range(3))
    times = np.arange(count, dtype=np.int64) * 1_234_567_891
    names = [f"j{index}" for index in range(joints)]
    data = encode_trajectory(5_000_000_007, frame_id, names, times, values)
    message = deserialize_message(data, JointTrajectory)
    assert (message.header.stamp.sec, message.header.stamp.nanosec, message.header.frame_id) == (
        5,
        7,
        frame_id,
    )
    assert message.joint_names == names
    for field, expected in zip(("positions", "velocities", "accelerations"), values, strict=True):
        np.testing.assert_array_equal(
            np.array([getattr(p, field) for p in message.points]), expected
        )
    assert [
        p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in message.points
    ] == times.tolist()
    assert all(len(p.effort) == 0 for p in message.points)
    for raw in (data, serialize_message(message)):
        read = decode_trajectory(raw, 100)
        assert (read.stamp_ns, read.frame_id, read.joint_names) == (5_000_000_007, frame_id, names)
        assert read.points[0] == times.tolist()
        for got, expected in zip(read.points[1:], values, strict=True):
            np.testing.assert_array_equal(np.asarray(got), expected)


def test_points_of_different_lengths_are_read_one_by_one():
    message = JointTrajectory(joint_names=["a", "b"])
    message.points = [
        JointTrajectoryPoint(positions=[1.0, 2.0], time_from_start=Duration(sec=1)),
        JointTrajectoryPoint(
            positions=[2.0, 3.0],
            velocities=[0.5, 0.0],
            effort=[1.0, 1.0],
            time_from_start=Duration(sec=2),
        ),
    ]
    read = decode_trajectory(serialize_message(message), 100)
    assert read.points[0] == [1_000_000_000, 2_000_000_000]
    assert [len(row) for row in read.points[2]] == [0, 2] and list(read.points[2][1]) == [0.5, 0.0]


def test_bytes_that_are_not_a_trajectory_are_refused():
    good = serialize_message(
        JointTrajectory(joint_names=["a"], points=[JointTrajectoryPoint(positions=[1.0])])
    )
    for bad in (good[:30], b"\x00\x00" + good[2:], good[:4], b""):
        with pytest.raises(MalformedBytesError):
            decode_trajectory(bad, 100)
    lie = bytearray(serialize_message(JointTrajectory(joint_names=["a"])))
    lie[-4:] = (10**6).to_bytes(4, "little")  # a million points in no bytes
    with pytest.raises(MalformedBytesError, match="1000000 points"):
        decode_trajectory(bytes(lie), 10**7)
    with pytest.raises(CommandError, match="points has 1000000 points: more than max_samples=100"):
        decode_trajectory(bytes(lie), 100)
