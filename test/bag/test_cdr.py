import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_control.bag.cdr import decode_joint_state, decode_joint_trajectory_point
from shaped_control.core.errors import BagError


def test_joint_state_decodes_like_rclpy_serialised_it():
    msg = JointState(
        name=["m1", "m2"], position=[0.1, -2.5], velocity=[3.0, 4.0], effort=[75.0, 0.0]
    )
    msg.header.stamp = Time(sec=12, nanosec=345_000_000)
    msg.header.frame_id = "odd"
    decoded = decode_joint_state(serialize_message(msg))
    assert decoded.stamp_ns == 12_345_000_000
    assert decoded.names == ("m1", "m2")
    np.testing.assert_array_equal(decoded.position, [0.1, -2.5])
    np.testing.assert_array_equal(decoded.velocity, [3.0, 4.0])
    np.testing.assert_array_equal(decoded.effort, [75.0, 0.0])


@pytest.mark.parametrize("frame", ["", "a", "abc", "abcdefg"])  # every alignment of the arrays
def test_joint_trajectory_point_decodes_like_rclpy_serialised_it(frame):
    msg = JointTrajectory(joint_names=["m1"])
    msg.header.stamp = Time(sec=1, nanosec=7)
    msg.header.frame_id = frame
    msg.points = [JointTrajectoryPoint(positions=[1.5], velocities=[0.25], accelerations=[-3.0])]
    decoded = decode_joint_trajectory_point(serialize_message(msg))
    assert decoded.stamp_ns == 1_000_000_007
    assert decoded.names == ("m1",)
    np.testing.assert_array_equal(decoded.position, [1.5])
    np.testing.assert_array_equal(decoded.velocity, [0.25])
    np.testing.assert_array_equal(decoded.acceleration, [-3.0])


def test_garbage_is_a_bag_error():
    with pytest.raises(BagError, match="not CDR"):
        decode_joint_state(b"\x07\x07")
    good = serialize_message(JointState(name=["m1"], position=[1.0]))
    with pytest.raises(BagError, match="truncated"):
        decode_joint_state(good[:40])  # inside the position array


def test_leading_stamp_is_read_from_the_bytes():
    from shaped_control.bag.cdr import leading_stamp_ns

    msg = JointState(name=["m1"])
    msg.header.stamp = Time(sec=3, nanosec=25)
    assert leading_stamp_ns(serialize_message(msg)) == 3_000_000_025
    with pytest.raises(BagError, match="too short for a stamp"):
        leading_stamp_ns(b"\x00\x01\x00\x00\x01")
