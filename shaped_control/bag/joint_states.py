"""One joint of a recorded ``sensor_msgs/JointState`` topic, as arrays, for identification.

``/joint_states`` (as joint_state_broadcaster publishes it) carries every joint by name in
each message; ``read_joint`` picks one joint's position, velocity and effort, stamped by
the messages' header stamps (the time of the sample, not of its arrival).
``read_payload`` reads the payload truth (``nav_msgs/Odometry``) for checking.
``read_imu`` reads one axis of a ``sensor_msgs/Imu`` (an accelerometer on the tip or the
payload). ``identification_signals`` hands them to core/identify.py, with what a
JointState bag cannot say given by the caller: when the excitation ended (identification
fits the free response after it), the actuator's limit and the model of the measured
joint. Jittered stamps (a joint_state_broadcaster publishes at an uneven period) are
resampled onto a uniform grid first, and the signals say so; a gap wider than
MAX_GAP_PERIODS periods is refused. No rclpy.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shaped_control.bag.cdr import decode_imu, decode_joint_state
from shaped_control.bag.columns import JOINT_STATE, require_types
from shaped_control.bag.reader import open_bag
from shaped_control.core.errors import BagError, require_finite
from shaped_control.core.identify import IdentificationSignals, MassModel
from shaped_control.wire import IMU, NS_PER_S, TOPIC_TYPES

#: The topic joint_state_broadcaster publishes.
JOINT_STATES = "/joint_states"
#: The MuJoCo plant's truth of the payload (nav_msgs/Odometry).
PAYLOAD_TRUTH = "/payload/truth"
#: The model of a joint nobody gave: no mass, spring or damper of its own, so every
#: oscillation the effort feels is counted as structural (a mode the shaper must cancel).
UNKNOWN_MASS = MassModel(0.0, 0.0, 0.0)
#: Stamps whose periods differ from their median by more than this share are jittered.
JITTER_TOLERANCE = 1e-3
#: A gap between two stamps wider than this many median periods is not resampled across:
#: interpolating over it would invent the motion in it.
MAX_GAP_PERIODS = 5.0
#: The axes of an Imu's linear acceleration.
IMU_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class JointSeries:
    """One joint over a run: header stamps (s) and the three JointState fields (SI units)."""

    joint: str
    t_s: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def read_joint(bag: str | Path, joint: str, topic: str = JOINT_STATES) -> JointSeries:
    """Joint ``joint`` of every message of ``topic`` in ``bag``, in stamp order.

    Raises BagError if the topic is not in the bag, or no message carries the joint, or a
    message that names it lacks its position, velocity or effort.
    """
    reader = open_bag(bag)
    if topic not in reader.topics():
        raise BagError(f"topic={topic} is not in bag {reader.path}")
    require_types(reader.path, reader.topics(), {topic: JOINT_STATE})
    rows = []
    for raw in reader.messages([topic]):
        sample = decode_joint_state(raw.data)
        if joint not in sample.names:
            continue
        index = sample.names.index(joint)
        fields = (sample.position, sample.velocity, sample.effort)
        if any(len(values) <= index for values in fields):
            raise BagError(
                f"joint={joint!r} has no position, velocity and effort in {topic} at "
                f"t={sample.stamp_ns / NS_PER_S:.6f} s"
            )
        rows.append((sample.stamp_ns, *(float(values[index]) for values in fields)))
    if not rows:
        raise BagError(f"joint={joint!r} is in no message of {topic} in bag {reader.path}")
    table = np.array(sorted(rows))
    return JointSeries(joint, table[:, 0] / NS_PER_S, table[:, 1], table[:, 2], table[:, 3])


def read_imu(bag: str | Path, topic: str, axis: str = "x") -> tuple[np.ndarray, np.ndarray]:
    """Header stamps (s) and one axis (m/s^2) of the linear acceleration of an Imu topic.

    In stamp order; BagError if the topic is not in the bag, is of another type (a
    JointState decoded as an Imu would be garbage) or holds no message.
    """
    if axis not in IMU_AXES:
        raise BagError(f"imu axis={axis!r} is not one of {', '.join(IMU_AXES)}")
    reader = open_bag(bag)
    if topic not in reader.topics():
        raise BagError(f"topic={topic} is not in bag {reader.path}")
    require_types(reader.path, reader.topics(), {topic: TOPIC_TYPES[IMU]})
    index = IMU_AXES.index(axis)
    rows = sorted(
        (sample.stamp_ns, float(sample.linear_acceleration[index]))
        for sample in (decode_imu(raw.data) for raw in reader.messages([topic]))
    )
    if not rows:
        raise BagError(f"topic={topic} holds no message in bag {reader.path}")
    table = np.array(rows)
    return table[:, 0] / NS_PER_S, table[:, 1]


def uniform_grid(
    t_s: np.ndarray, what: str, max_gap_periods: float = MAX_GAP_PERIODS
) -> np.ndarray:
    """The uniform grid (median period) that jittered stamps ``t_s`` are resampled onto.

    ``t_s`` itself if its periods are even (within JITTER_TOLERANCE). BagError, naming
    ``what``, if two stamps are equal or a gap is wider than ``max_gap_periods`` periods.
    """
    periods = np.diff(t_s)
    if periods.size == 0:
        return t_s
    if np.any(periods <= 0.0):
        at = float(t_s[int(np.argmin(periods))])
        raise BagError(f"{what}: two messages share the stamp t={at:.6f} s")
    period = float(np.median(periods))
    widest = int(np.argmax(periods))
    if periods[widest] > max_gap_periods * period:
        raise BagError(
            f"{what}: a gap of {periods[widest]:.4f} s in its stamps at t={t_s[widest]:.3f} s, "
            f"more than max_gap_periods={max_gap_periods:g} periods ({max_gap_periods * period:.4f}"
            " s): resampling across it would invent the motion in it (identify the part "
            "before or after it)"
        )
    if np.max(np.abs(periods - period)) <= JITTER_TOLERANCE * period:
        return t_s
    count = math.floor((t_s[-1] - t_s[0]) / period) + 1
    return t_s[0] + period * np.arange(count)


def resampled(series: JointSeries) -> tuple[JointSeries, str | None]:
    """``series`` on a uniform grid if its stamps are jittered, and a sentence saying so.

    Linear interpolation between the samples (their stamps are the times they were
    taken); the sentence gives the median period and the spread. Gaps: see uniform_grid.
    """
    grid = uniform_grid(series.t_s, f"joint={series.joint!r}")
    if grid is series.t_s:
        return series, None
    periods = 1e3 * np.diff(series.t_s)
    note = (
        f"joint {series.joint}'s stamps are jittered (periods {periods.min():.3f} to "
        f"{periods.max():.3f} ms, median {float(np.median(periods)):.3f} ms): resampled by "
        f"linear interpolation onto a uniform {1e3 * (grid[1] - grid[0]):.3f} ms grid "
        f"({grid.size} samples)"
    )
    fields = (series.position, series.velocity, series.effort)
    return JointSeries(series.joint, grid, *(np.interp(grid, series.t_s, f) for f in fields)), note


def _odometry_position(data: bytes) -> tuple[int, tuple[float, float, float]]:
    """Stamp (ns) and pose position of a nav_msgs/Odometry's CDR bytes."""
    if len(data) < 12 or data[1] not in (0, 1):
        raise BagError("Odometry message is not CDR")
    order = "<" if data[1] else ">"
    seconds, nanoseconds = struct.unpack_from(order + "iI", data, 4)
    at = 12
    for _ in range(2):  # header.frame_id, child_frame_id
        at += (-(at - 4)) % 4
        (length,) = struct.unpack_from(order + "I", data, at)
        at += 4 + length
    at += (-(at - 4)) % 8
    if at + 24 > len(data):
        raise BagError("Odometry message is truncated")
    return seconds * NS_PER_S + nanoseconds, struct.unpack_from(order + "3d", data, at)


def read_payload(bag: str | Path, topic: str = PAYLOAD_TRUTH) -> tuple[np.ndarray, np.ndarray]:
    """Header stamps (s) and world positions (n, 3) of an Odometry topic, in stamp order."""
    reader = open_bag(bag)
    if topic not in reader.topics():
        raise BagError(f"topic={topic} is not in bag {reader.path}")
    require_types(reader.path, reader.topics(), {topic: "nav_msgs/msg/Odometry"})
    rows = sorted(_odometry_position(raw.data) for raw in reader.messages([topic]))
    stamps = np.array([stamp for stamp, _ in rows], dtype=float) / NS_PER_S
    return stamps, np.array([position for _, position in rows], dtype=float).reshape(-1, 3)


def payload_offset(bag: str | Path, joint: str) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (s) and the payload's x minus the position of slide ``joint`` (a trolley's).

    The swing of a crane's payload as the truth shows it; BagError if the two topics do
    not hold the same stamps.
    """
    t_s, payload = read_payload(bag)
    carrier = read_joint(bag, joint)
    if not np.array_equal(t_s, carrier.t_s):
        raise BagError(f"{PAYLOAD_TRUTH} and the joint states of {joint} differ in their stamps")
    return t_s, payload[:, 0] - carrier.position


def _imu_on(grid: np.ndarray, imu: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The accelerometer's axis at the joint's stamps (linear interpolation).

    BagError if it does not cover the joint's recording, or has a gap (see uniform_grid).
    """
    t_s, values = imu
    uniform_grid(t_s, "the imu")  # refuses equal stamps and gaps
    if t_s[0] > grid[0] or t_s[-1] < grid[-1]:
        raise BagError(
            f"the imu covers t={t_s[0]:.3f} to {t_s[-1]:.3f} s, not the joint's recording "
            f"(t={grid[0]:.3f} to {grid[-1]:.3f} s)"
        )
    return np.interp(grid, t_s, values)


def identification_signals(
    series: JointSeries,
    excitation_end_s: float,
    *,
    umax_n: float = math.inf,
    mass: MassModel = UNKNOWN_MASS,
    imu: tuple[np.ndarray, np.ndarray] | None = None,
) -> IdentificationSignals:
    """The signals core identification reads, from one joint's effort and position.

    A JointState bag holds no reference: the reference is taken as moving until
    ``excitation_end_s`` and constant after it, so the free response after the excitation
    is what is fitted. ``umax_n``: the actuator's limit (samples at it are not free);
    ``mass``: the joint's own model (default: unknown, see UNKNOWN_MASS); ``imu``: stamps
    and one axis of an accelerometer (``read_imu``), taken at the joint's stamps. Jittered
    stamps are resampled (``resampled``), and the signals' notes say so.
    """
    end_s = require_finite("excitation_end_s", excitation_end_s, "a JointState identification")
    start_s = float(series.t_s[0])
    if not start_s < end_s < float(series.t_s[-1]):
        raise BagError(
            f"excitation_end_s={end_s!r} is outside the recording of {series.joint} "
            f"({start_s:.3f} to {float(series.t_s[-1]):.3f} s)"
        )
    series, note = resampled(series)
    return IdentificationSignals(
        t_s=series.t_s,
        shaped_pos=np.minimum(series.t_s, end_s),
        effort=series.effort,
        x1=series.position,
        umax_n=umax_n,
        mass=mass,
        imu=None if imu is None else _imu_on(series.t_s, imu),
        notes=() if note is None else (note,),
    )
