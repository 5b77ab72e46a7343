"""The per-step messages as CDR bytes: exact for rclpy and rosbags, read back, refused when bad."""

import math
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_control.nodes import messages
from shaped_control.nodes.messages import MessageFault

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
STAMP = 1_234_567_891_234  # 1234 s and 567,891,234 ns
finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)

#: Each writer's bytes and what rclpy must decode from them.
CASES = {
    "clock": (messages.ClockWriter().fill(STAMP), Clock, "rosgraph_msgs/msg/Clock"),
    "measured": (
        messages.MeasuredWriter().fill(STAMP, (0.5, -0.25)),
        JointState,
        "sensor_msgs/msg/JointState",
    ),
    "truth": (
        messages.TruthWriter().fill(STAMP, (1.0, 2.0, 3.0, 4.0), 7.5),
        JointState,
        "sensor_msgs/msg/JointState",
    ),
    "effort": (messages.EffortWriter().fill(STAMP, -3.5), JointState, "sensor_msgs/msg/JointState"),
    "reference": (
        messages.ReferenceWriter().fill(STAMP, (0.1, 0.2, 0.3)),
        JointTrajectory,
        "trajectory_msgs/msg/JointTrajectory",
    ),
}


@pytest.mark.parametrize("case", CASES)
def test_the_bytes_are_exact_cdr_for_rclpy_and_rosbags(case):
    data, kind, type_name = CASES[case]
    msg = deserialize_message(data, kind)
    stamp = msg.clock if kind is Clock else msg.header.stamp
    assert stamp.sec * 10**9 + stamp.nanosec == STAMP
    # rclpy serialises the same message to the same bytes, then pads the end (up to 8);
    # only padding bytes, whose content CDR leaves open, may differ
    again = serialize_message(msg)
    assert len(data) <= len(again) <= len(data) + 8
    layout = {
        "clock": messages.CLOCK_LAYOUT, "measured": messages.MEASURED_LAYOUT,
        "truth": messages.TRUTH_LAYOUT, "effort": messages.EFFORT_LAYOUT,
        "reference": messages.REFERENCE_LAYOUT,
    }[case]  # fmt: skip
    assert layout.unpack(again[: len(data)]) == layout.unpack(data)
    # an independent reader (rosbags, which refuses trailing bytes) reads them too
    decoded = TYPESTORE.deserialize_cdr(data, type_name)
    if kind is JointState:
        assert list(decoded.name) == list(msg.name)
        assert list(decoded.position) == list(msg.position)
        assert list(decoded.velocity) == list(msg.velocity)
        assert list(decoded.effort) == list(msg.effort)
    elif kind is JointTrajectory:
        assert list(decoded.points[0].accelerations) == [0.3]


def test_the_fields_land_where_rclpy_puts_them():
    truth = deserialize_message(CASES["truth"][0], JointState)
    assert truth.name == ["m1", "m2"]
    assert list(truth.position) == [1.0, 3.0]  # x1, x2
    assert list(truth.velocity) == [2.0, 4.0]  # v1, v2
    assert list(truth.effort) == [7.5, 0.0]
    reference = deserialize_message(CASES["reference"][0], JointTrajectory)
    point = reference.points[0]
    assert reference.joint_names == ["m1"]
    assert (point.positions[0], point.velocities[0], point.accelerations[0]) == (0.1, 0.2, 0.3)
    assert len(reference.points) == 1 and not point.effort


@given(stamp=st.integers(0, 2**31 * 10**9 - 1), x=finite, v=finite)
def test_a_measured_state_reads_back_exactly(stamp, x, v):
    assert messages.read_measured(messages.MeasuredWriter().fill(stamp, (x, v))) == (stamp, (x, v))


def _serialised(msg):
    """What a foreign rclpy publisher's bytes look like: rclpy's serialiser (its end padding
    kept, its padding bytes unset)."""
    return serialize_message(msg)


def test_messages_of_another_shape_are_read_in_general():
    foreign = JointState(name=["m1"], position=[0.5], velocity=[1.5], effort=[9.0])
    foreign.header.frame_id = "base_link"
    foreign.header.stamp.sec, foreign.header.stamp.nanosec = 3, 25
    data = _serialised(foreign)
    assert messages.MEASURED_LAYOUT.unpack(data) is None  # not the graph's own shape
    assert messages.read_measured(data) == (3_000_000_025, (0.5, 1.5))
    reference = JointTrajectory(joint_names=["m1"])
    reference.header.frame_id = "odd"
    reference.points = [
        JointTrajectoryPoint(positions=[1.0], velocities=[2.0], accelerations=[3.0])
    ]
    assert messages.read_reference(_serialised(reference)) == (0, (1.0, 2.0, 3.0))
    effort = JointState(name=["m1"], effort=[4.0])
    effort.header.frame_id = "x"
    assert messages.read_effort(_serialised(effort)) == (0, (4.0,))


def test_big_endian_cdr_is_read_in_general():
    little = messages.MeasuredWriter().fill(STAMP, (0.5, -0.25))
    msg = deserialize_message(little, JointState)
    big = bytearray(b"\x00\x00\x00\x00")
    big += struct.pack(">iI", *divmod(STAMP, 10**9))
    big += struct.pack(">I", 1) + b"\x00" + bytes(3)  # frame_id "", padding
    big += struct.pack(">II", 1, 3) + b"m1\x00" + bytes(1)
    big += struct.pack(">I", 1) + struct.pack(">d", msg.position[0])  # aligned already
    big += struct.pack(">I", 1) + bytes(4) + struct.pack(">d", msg.velocity[0])
    big += struct.pack(">I", 0)
    assert messages.read_measured(bytes(big)) == (STAMP, (0.5, -0.25))


@pytest.mark.parametrize(
    ("msg", "reader", "reason"),
    [
        (
            JointState(name=["m2"], position=[0.0], velocity=[0.0]),
            "measured",
            MessageFault.MISNAMED,
        ),
        (JointState(name=["m1"], position=[0.0]), "measured", MessageFault.MALFORMED),
        (
            JointState(name=["m1"], position=[math.nan], velocity=[0.0]),
            "measured",
            MessageFault.NON_FINITE,
        ),
        (
            JointState(name=["m1"], position=[1e7], velocity=[0.0]),
            "measured",
            MessageFault.OUT_OF_RANGE,
        ),
        (JointState(name=["m1", "m2"], effort=[1.0, 2.0]), "effort", MessageFault.MISNAMED),
        (JointState(name=["m1"], effort=[1.0, 2.0]), "effort", MessageFault.MALFORMED),
        (JointState(name=["m1"], effort=[math.inf]), "effort", MessageFault.NON_FINITE),
        (JointTrajectory(joint_names=["m1"]), "reference", MessageFault.MALFORMED),  # no point
        (
            JointTrajectory(
                joint_names=["m1"],
                points=[
                    JointTrajectoryPoint(positions=[0.0], velocities=[0.0], accelerations=[0.0])
                ]
                * 2,
            ),
            "reference",
            MessageFault.MALFORMED,
        ),
        (
            JointTrajectory(
                joint_names=["m1"],
                points=[
                    JointTrajectoryPoint(
                        positions=[0.0], velocities=[-math.inf], accelerations=[0.0]
                    )
                ],
            ),
            "reference",
            MessageFault.NON_FINITE,
        ),
    ],
)
def test_bad_messages_are_refused_with_their_reason(msg, reader, reason):
    read = getattr(messages, f"read_{reader}")
    assert read(_serialised(msg)) is reason


def test_bytes_that_are_not_cdr_are_malformed():
    good = messages.MeasuredWriter().fill(STAMP, (0.5, -0.25))
    for data in (b"", b"\x07\x07", good[:40], b"\x00\x05" + good[2:]):
        assert messages.read_measured(data) is MessageFault.MALFORMED
    assert messages.read_clock(b"\x00\x01\x00\x00\x01") is MessageFault.MALFORMED


def test_a_fault_in_the_graphs_own_shape_is_refused_too():
    assert (
        messages.read_effort(messages.EffortWriter().fill(1, math.nan)) is MessageFault.NON_FINITE
    )
    bad = messages.ReferenceWriter().fill(1, (0.0, 2e6, 0.0))
    assert messages.read_reference(bad) is MessageFault.OUT_OF_RANGE


@given(
    first=st.tuples(st.integers(0, 2**31 * 10**9 - 1), st.lists(finite, min_size=6, max_size=6)),
    second=st.tuples(st.integers(0, 2**31 * 10**9 - 1), st.lists(finite, min_size=6, max_size=6)),
)
def test_a_packer_reused_gives_each_message_its_own_bytes(first, second):
    """A writer's packer overwrites one buffer in place: nothing of a message stays in the next."""
    layout = messages.TRUTH_LAYOUT
    packer = layout.packer()
    kept = packer(first[0], first[1])
    again = packer(second[0], second[1])
    assert again == layout.packer()(second[0], second[1])  # as from a fresh buffer
    assert kept == layout.packer()(first[0], first[1])  # the bytes given out do not change
    assert layout.unpack(again) == (second[0], tuple(second[1]))


def test_a_packer_refuses_the_wrong_number_of_values():
    with pytest.raises(ValueError, match="expected 2 values, got 3"):
        messages.MEASURED_LAYOUT.packer()(0, (1.0, 2.0, 3.0))
