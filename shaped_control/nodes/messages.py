"""Topics of the graph and fast conversion between their messages and numpy samples.

Every message is stamped with the time of the sample it describes, in SI units, with the
joint names ``m1`` (measured, actuated) and ``m2`` (the unobservable mass). Writers keep
one preallocated message each and overwrite its fields in place (``publish`` serialises
at once, so reuse is safe): building messages is a visible part of a lockstep cycle.
Readers check names, lengths, finiteness and range (``SIGNAL_LIMIT``) and return a
:class:`Rejected` reason instead of a sample when a message must be dropped.
"""

from __future__ import annotations

import enum
import math
from array import array

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_control.core.controllers import SIGNAL_LIMIT
from shaped_control.core.freshness import Verdict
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
    "MeasuredWriter", "ReferenceWriter", "Rejected", "TruthWriter", "read_effort", "read_measured",
    "read_reference", "set_stamp", "stamp_ns",
]  # fmt: skip

_CLASSES = {cls.__name__: cls for cls in (Clock, JointTrajectory, JointState, DiagnosticArray, Imu)}
#: Every topic of the graph and its message class, by the wire contract's type names.
TOPICS: dict[str, type] = {
    topic: _CLASSES[type_name.rsplit("/", 1)[1]] for topic, type_name in TOPIC_TYPES.items()
}


class Rejected(enum.Enum):
    """Why an incoming message was dropped (each reason is counted in diagnostics)."""

    NON_FINITE = "non_finite"
    OUT_OF_RANGE = "out_of_range"  # finite but beyond SIGNAL_LIMIT: a fault, not a state
    MISNAMED = "misnamed"
    MALFORMED = "malformed"
    STALE = "stale"  # older than the freshness rule allows (or behind the current step)
    AHEAD = "ahead"  # stamped further ahead than the freshness rule allows
    OFF_STEP = "off_step"  # lockstep: stamped off the step grid

    @classmethod
    def of(cls, verdict: Verdict) -> Rejected:
        """The drop reason of a refusing freshness verdict (STALE, AHEAD or OFF_STEP)."""
        return cls(verdict.value)


def stamp_ns(stamp: Time) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def set_stamp(stamp: Time, time_ns: int) -> None:
    """Overwrite ``stamp`` in place with ``time_ns`` (integer nanoseconds)."""
    stamp.sec, stamp.nanosec = divmod(time_ns, NS_PER_S)


def _fault(*values: float) -> Rejected | None:
    """NON_FINITE or OUT_OF_RANGE if a value is one, else None."""
    if all(abs(value) <= SIGNAL_LIMIT for value in values):  # the usual case; NaN fails it
        return None
    if not all(math.isfinite(value) for value in values):
        return Rejected.NON_FINITE
    return Rejected.OUT_OF_RANGE


class ClockWriter:
    """``rosgraph_msgs/Clock`` for sim time t_k."""

    def __init__(self) -> None:
        self.msg = Clock()

    def fill(self, time_ns: int) -> Clock:
        """The message for ``time_ns``."""
        set_stamp(self.msg.clock, time_ns)
        return self.msg


class ReferenceWriter:
    """``trajectory_msgs/JointTrajectory`` with one point: position, velocity, acceleration."""

    def __init__(self) -> None:
        self.msg = JointTrajectory(joint_names=[M1])
        self._point = JointTrajectoryPoint(
            positions=array("d", (0.0,)),
            velocities=array("d", (0.0,)),
            accelerations=array("d", (0.0,)),
        )
        self.msg.points = [self._point]

    def fill(self, time_ns: int, sample: np.ndarray) -> JointTrajectory:
        """The message for ``sample`` = (m, m/s, m/s^2) at ``time_ns``."""
        set_stamp(self.msg.header.stamp, time_ns)
        point = self._point
        point.positions[0] = float(sample[0])
        point.velocities[0] = float(sample[1])
        point.accelerations[0] = float(sample[2])
        return self.msg


class MeasuredWriter:
    """``sensor_msgs/JointState`` of m1: the measured position (m) and velocity (m/s)."""

    def __init__(self) -> None:
        self.msg = JointState(name=[M1], position=array("d", (0.0,)), velocity=array("d", (0.0,)))

    def fill(self, time_ns: int, measured: np.ndarray) -> JointState:
        """The message for ``measured`` = (x1, v1) at ``time_ns``."""
        msg = self.msg
        set_stamp(msg.header.stamp, time_ns)
        msg.position[0] = float(measured[0])
        msg.velocity[0] = float(measured[1])
        return msg


class TruthWriter:
    """``sensor_msgs/JointState`` of m1 and m2, exact, with the effort applied from t_k on."""

    def __init__(self) -> None:
        self.msg = JointState(
            name=[M1, M2],
            position=array("d", (0.0, 0.0)),
            velocity=array("d", (0.0, 0.0)),
            effort=array("d", (0.0, 0.0)),
        )

    def fill(self, time_ns: int, state: np.ndarray, effort_n: float) -> JointState:
        """The message for ``state`` = (x1, v1, x2, v2) and ``effort_n`` at ``time_ns``."""
        msg = self.msg
        set_stamp(msg.header.stamp, time_ns)
        msg.position[0] = float(state[0])
        msg.velocity[0] = float(state[1])
        msg.position[1] = float(state[2])
        msg.velocity[1] = float(state[3])
        msg.effort[0] = float(effort_n)
        return msg


class EffortWriter:
    """``sensor_msgs/JointState`` of m1 carrying the force (N); the stamp is the state's."""

    def __init__(self) -> None:
        self.msg = JointState(name=[M1], effort=array("d", (0.0,)))

    def fill(self, time_ns: int, effort_n: float) -> JointState:
        """The message for ``effort_n`` answering the state sampled at ``time_ns``."""
        set_stamp(self.msg.header.stamp, time_ns)
        self.msg.effort[0] = float(effort_n)
        return self.msg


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


def read_reference(msg: JointTrajectory) -> np.ndarray | Rejected:
    """(position, velocity, acceleration) of a one-point reference for m1, or why not."""
    if msg.joint_names != [M1]:
        return Rejected.MISNAMED
    if len(msg.points) != 1:
        return Rejected.MALFORMED
    point = msg.points[0]
    if len(point.positions) != 1 or len(point.velocities) != 1 or len(point.accelerations) != 1:
        return Rejected.MALFORMED
    position, velocity, acceleration = (
        point.positions[0],
        point.velocities[0],
        point.accelerations[0],
    )
    fault = _fault(position, velocity, acceleration)
    return fault or np.array((position, velocity, acceleration))


def read_measured(msg: JointState) -> np.ndarray | Rejected:
    """(x1, v1) of a measured-state message, or why not."""
    if msg.name != [M1]:
        return Rejected.MISNAMED
    if len(msg.position) != 1 or len(msg.velocity) != 1:
        return Rejected.MALFORMED
    position, velocity = msg.position[0], msg.velocity[0]
    fault = _fault(position, velocity)
    return fault or np.array((position, velocity))


def read_effort(msg: JointState) -> float | Rejected:
    """The force (N) of an effort message, or why not."""
    if msg.name != [M1]:
        return Rejected.MISNAMED
    if len(msg.effort) != 1:
        return Rejected.MALFORMED
    effort = msg.effort[0]
    return _fault(effort) or effort
