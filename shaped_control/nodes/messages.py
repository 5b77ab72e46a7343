"""Topics of the graph and fast conversion between their serialised messages and samples.

Every message is stamped with the time of the sample it describes, in SI units, with the
joint names ``m1`` (measured, actuated) and ``m2`` (the unobservable mass). The per-step
messages travel as their CDR bytes (publishers take ``bytes``, subscriptions are
``raw=True``): writers fill a fixed layout (``bag.cdr_layouts``) and readers read one,
which skips rclpy's conversion to and from Python objects, the largest cost of a
lockstep step. A message of another shape (a foreign publisher's frame_id, more joints,
big-endian CDR) is decoded in general by ``bag.cdr`` and judged the same way. Readers
check names, lengths, finiteness and range (``SIGNAL_LIMIT``) and return a
:class:`MessageFault` instead of ``(stamp_ns, values)`` when a message must be dropped
(its stamp is judged apart, by ``core.freshness``).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory

from shaped_control.bag.cdr import (
    StampedJoints,
    decode_joint_state,
    decode_joint_trajectory_point,
    leading_stamp_ns,
)
from shaped_control.bag.cdr_layouts import (
    Layout,
    clock_layout,
    joint_state_layout,
    trajectory_point_layout,
)
from shaped_control.core.controllers import SIGNAL_LIMIT
from shaped_control.core.errors import BagError
from shaped_control.core.imu import GRAVITY_M_S2
from shaped_control.wire import (
    CLOCK,
    DIAGNOSTICS,
    EFFORT,
    IMU,
    M1,
    M2,
    MEASURED,
    NS_PER_S,
    REFERENCE_RAW,
    REFERENCE_SHAPED,
    SATURATION,
    TOPIC_TYPES,
    TRUTH,
)

__all__ = [  # the wire contract's names too, so that nodes need one import
    "CLOCK", "DIAGNOSTICS", "EFFORT", "IMU", "M1", "M2", "MEASURED", "NS_PER_S", "REFERENCE_RAW",
    "REFERENCE_SHAPED", "SATURATION", "TOPICS", "TRUTH", "ClockWriter", "EffortWriter", "ImuWriter",
    "MeasuredWriter", "MessageFault", "ReferenceWriter", "TruthWriter", "raw_publish", "read_clock",
    "read_effort", "read_measured", "read_reference", "set_stamp", "stamp_ns",
]  # fmt: skip

_CLASSES = {cls.__name__: cls for cls in (Clock, JointTrajectory, JointState, DiagnosticArray, Imu)}
#: Every topic of the graph and its message class, by the wire contract's type names.
TOPICS: dict[str, type] = {
    topic: _CLASSES[type_name.rsplit("/", 1)[1]] for topic, type_name in TOPIC_TYPES.items()
}


class MessageFault(enum.Enum):
    """What is wrong with an incoming message's content (each is counted in diagnostics)."""

    NON_FINITE = "non_finite"
    OUT_OF_RANGE = "out_of_range"  # finite but beyond SIGNAL_LIMIT: a fault, not a state
    MISNAMED = "misnamed"
    MALFORMED = "malformed"


def stamp_ns(stamp: Time) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def raw_publish(publisher: Publisher) -> Callable[[bytes], None]:
    """Publish serialised bytes on ``publisher`` through rclpy's lowest layer, bound once.

    ``Publisher.publish`` checks the message's type and holds the handle on each call;
    a node that sends only the bytes of its own layouts, once a step, calls the handle's
    ``publish_raw`` itself: the same rcl call, the same bytes over DDS. A destroyed
    publisher's handle raises rclpy's InvalidHandle or RCLError as ``publish`` would.
    """
    return publisher.handle.publish_raw


def set_stamp(stamp: Time, time_ns: int) -> None:
    """Overwrite ``stamp`` in place with ``time_ns`` (integer nanoseconds)."""
    stamp.sec, stamp.nanosec = divmod(time_ns, NS_PER_S)


#: ``_WITHIN(abs(value))``: whether a value is within SIGNAL_LIMIT (False for NaN).
_WITHIN = float(SIGNAL_LIMIT).__ge__


def _fault(values: Sequence[float]) -> MessageFault | None:
    """NON_FINITE or OUT_OF_RANGE if a value is one, else None."""
    if all(map(_WITHIN, map(abs, values))):  # the usual case, in C; NaN fails it
        return None
    if not all(map(math.isfinite, values)):
        return MessageFault.NON_FINITE
    return MessageFault.OUT_OF_RANGE


#: The exact bytes of each per-step message the graph sends (see ``bag.cdr_layouts``).
CLOCK_LAYOUT = clock_layout()
REFERENCE_LAYOUT = trajectory_point_layout((M1,))
MEASURED_LAYOUT = joint_state_layout((M1,), position=1, velocity=1, effort=0)
TRUTH_LAYOUT = joint_state_layout((M1, M2), position=2, velocity=2, effort=2)
EFFORT_LAYOUT = joint_state_layout((M1,), position=0, velocity=0, effort=1)


class ClockWriter:
    """``rosgraph_msgs/Clock`` for sim time t_k: ``fill(time_ns)`` gives its bytes."""

    def __init__(self) -> None:
        self.fill: Callable[[int], bytes] = CLOCK_LAYOUT.packer()


class ReferenceWriter:
    """``trajectory_msgs/JointTrajectory`` with one point: position, velocity, acceleration.

    ``fill(time_ns, sample)`` gives the bytes for ``sample`` = (m, m/s, m/s^2).
    """

    def __init__(self) -> None:
        self.fill: Callable[[int, Sequence[float]], bytes] = REFERENCE_LAYOUT.packer()


class MeasuredWriter:
    """``sensor_msgs/JointState`` of m1: the measured position (m) and velocity (m/s).

    ``fill(time_ns, measured)`` gives the bytes for ``measured`` = (x1, v1).
    """

    def __init__(self) -> None:
        self.fill: Callable[[int, Sequence[float]], bytes] = MEASURED_LAYOUT.packer()


class TruthWriter:
    """``sensor_msgs/JointState`` of m1 and m2, exact, with the effort applied from t_k on."""

    def __init__(self) -> None:
        self._pack = TRUTH_LAYOUT.packer()

    def fill(self, time_ns: int, state: Sequence[float], effort_n: float) -> bytes:
        """The message for ``state`` = (x1, v1, x2, v2) and ``effort_n`` at ``time_ns``."""
        x1, v1, x2, v2 = state
        return self._pack(time_ns, (x1, x2, v1, v2, effort_n, 0.0))


class EffortWriter:
    """``sensor_msgs/JointState`` of m1 carrying the force (N); the stamp is the state's."""

    def __init__(self) -> None:
        self._pack = EFFORT_LAYOUT.packer()

    def fill(self, time_ns: int, effort_n: float) -> bytes:
        """The message for ``effort_n`` answering the state sampled at ``time_ns``."""
        return self._pack(time_ns, (effort_n,))


class ImuWriter:
    """``sensor_msgs/Imu`` of the accelerometer on the tool (frame ``m2``).

    linear_acceleration.x is the tool's acceleration along the motion, z reads gravity;
    orientation and angular velocity are not measured (covariance[0] = -1, as the
    message says), the acceleration's covariance is the noise variance.
    """

    def __init__(self, noise_m_s2: float) -> None:
        self.msg = Imu()
        self.msg.header.frame_id = M2
        self.msg.orientation_covariance[0] = -1.0
        self.msg.angular_velocity_covariance[0] = -1.0
        variance = noise_m_s2 * noise_m_s2
        for index in (0, 4, 8):
            self.msg.linear_acceleration_covariance[index] = variance
        self.msg.linear_acceleration.z = GRAVITY_M_S2

    def fill(self, time_ns: int, acceleration_m_s2: float) -> Imu:
        """The message for the tool's acceleration at ``time_ns``."""
        set_stamp(self.msg.header.stamp, time_ns)
        self.msg.linear_acceleration.x = float(acceleration_m_s2)
        return self.msg


#: A message read: its stamp (ns) and values, or why it was dropped.
Read = tuple[int, tuple[float, ...]] | MessageFault


def _read(
    data: bytes, layout: Layout, decode: Callable[[bytes], StampedJoints], fields: tuple[str, ...]
) -> Read:
    """The stamp and the first value of each of ``fields`` of a message for m1, or why not.

    The graph's own shape is read with ``layout``; any other is decoded in general.
    """
    read = layout.unpack(data)
    if read is None:
        read = _decoded(data, decode, fields)
        if isinstance(read, MessageFault):
            return read
    if all(map(_WITHIN, map(abs, read[1]))):  # the usual case: no call of _fault
        return read
    return _fault(read[1]) or read


def _decoded(
    data: bytes, decode: Callable[[bytes], StampedJoints], fields: tuple[str, ...]
) -> Read:
    """A message of another shape, decoded in general, or why it is dropped.

    It must name the joint m1 only, with one value in each of ``fields`` (a trajectory:
    one point).
    """
    try:
        joints = decode(data)
    except BagError:
        return MessageFault.MALFORMED
    if joints.names != (M1,):
        return MessageFault.MISNAMED
    arrays = [getattr(joints, field) for field in fields]
    if joints.points != 1 or any(array.size != 1 for array in arrays):
        return MessageFault.MALFORMED
    return joints.stamp_ns, tuple(float(array[0]) for array in arrays)


def read_reference(data: bytes) -> Read:
    """The stamp and (position, velocity, acceleration) of a one-point reference for m1."""
    fields = ("position", "velocity", "acceleration")
    return _read(data, REFERENCE_LAYOUT, decode_joint_trajectory_point, fields)


def read_measured(data: bytes) -> Read:
    """The stamp and (x1, v1) of a measured-state message."""
    return _read(data, MEASURED_LAYOUT, decode_joint_state, ("position", "velocity"))


def read_effort(data: bytes) -> Read:
    """The stamp and (force,) (N) of an effort message."""
    return _read(data, EFFORT_LAYOUT, decode_joint_state, ("effort",))


def read_clock(data: bytes) -> int | MessageFault:
    """The time (ns) of a ``rosgraph_msgs/Clock``."""
    read = CLOCK_LAYOUT.unpack(data)
    if read is not None:
        return read[0]
    try:
        return leading_stamp_ns(data)
    except BagError:
        return MessageFault.MALFORMED
