"""Shaping whole joint trajectories, as a JointTrajectoryController would execute them.

``read_trajectory`` checks a JointTrajectory's content (names, times, values) and refuses
it with one line naming the field and the value. ``TrajectoryShaper.shape`` samples the
trajectory at the sample period the way the controller interpolates it (core/
jtc_interpolation), convolves each joint with its own discrete shaper (``shape_signal``,
the offline form of the streaming shaper: the same sums), and returns the shaped
trajectory on that grid: positions, velocities and accelerations are each the shaped
input's, so they agree with each other, and the last sample is the input's final
positions exactly.

Replacement, as the controller does it: a trajectory that arrives while a shaped one is
still running keeps the running command up to its start (the header stamp, or now for a
stamp of zero) and goes on from the command's state there, from where the shaped output
is: the raw command the shaper convolves is one continuous signal, so the shaped output
neither jumps in position nor (when the points carry velocities) in velocity. A point due
at or before that instant is dropped, as the controller drops points in the past. A
change of shaper applies from the next trajectory that starts at rest, so a running one
is never switched mid-move. Plain numpy: no ROS import.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shaped_control.core.discrete import DiscreteShaper, shape_signal
from shaped_control.core.errors import shown
from shaped_control.core.joint_shapers import (
    CommandError,
    MisnamedCommandError,
    NonFiniteCommandError,
)
from shaped_control.core.jtc_interpolation import JointSamples, Knots, sample

NS_PER_S = 1_000_000_000


@dataclass(frozen=True, eq=False)
class TrajectoryCommand:
    """A checked JointTrajectory: its header, its joints and its points as knots.

    ``columns[c]`` is the index, in the shaper's joints, of the message's joint c; the
    knots' columns are in the message's order (the shaped output keeps that order).
    """

    stamp_ns: int  # header stamp; 0 means "now", as for the controller
    frame_id: str
    joint_names: tuple[str, ...]
    columns: tuple[int, ...]
    times_ns: np.ndarray  # time_from_start of each point (int64 ns)
    knots: Knots  # times in s from the start


@dataclass(frozen=True, eq=False)
class ShapedTrajectory:
    """The shaped trajectory: the input's header and joints, points every sample period."""

    stamp_ns: int
    frame_id: str
    joint_names: tuple[str, ...]
    times_from_start_ns: np.ndarray  # (m,) int64
    samples: JointSamples  # (m, J), columns as joint_names


def _names(joint_names: Sequence[str], joints: Sequence[str]) -> tuple[int, ...]:
    """The shaper's index of each of ``joint_names``; ConfigError if they do not match."""
    if not joint_names:
        raise MisnamedCommandError(
            f"joint_names=[] is empty: expected the joints {', '.join(joints)}"
        )
    for index, name in enumerate(joint_names):
        if name in joint_names[:index]:
            first = list(joint_names).index(name)
            raise MisnamedCommandError(
                f"joint_names[{index}]={shown(name)} repeats joint_names[{first}]: "
                "expected each joint once"
            )
        if name not in joints:
            raise MisnamedCommandError(
                f"joint_names[{index}]={shown(name)} is not a joint of the shaper: expected "
                + ", ".join(joints)
            )
    for name in joints:
        if name not in joint_names:
            raise MisnamedCommandError(
                f"joint {name!r} of the params is not in joint_names={shown(list(joint_names))}"
                ": every configured joint must be commanded"
            )
    return tuple(joints.index(name) for name in joint_names)


def _field(
    rows: Sequence | np.ndarray, name: str, joints: int, required: bool
) -> np.ndarray | None:
    """The values of one field of every point as (n, J), or None if no point carries it.

    ``rows`` holds a sequence per point, or is an array (n, length) when all have one length.
    """
    if isinstance(rows, np.ndarray):
        if rows.shape[1] == 0 and not required:
            return None
        if rows.shape[1] != joints:
            raise CommandError(
                f"points[0].{name} has {rows.shape[1]} values: expected {joints} (one per "
                "joint name)"
            )
        values = np.asarray(rows, dtype=float)
    else:
        values = _rows(rows, name, joints, required)
        if values is None:
            return None
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        point, joint = divmod(int(bad[0]), joints)
        raise NonFiniteCommandError(
            f"points[{point}].{name}[{joint}]={float(values[point, joint])!r} is not finite: "
            "expected a finite number"
        )
    return values


def _rows(rows: Sequence, name: str, joints: int, required: bool) -> np.ndarray | None:
    """One field's rows as (n, J), each checked: J values, or (not required) none at all."""
    carried = len(rows[0]) if rows else 0
    if carried == 0 and not required:
        for index, row in enumerate(rows):
            if len(row):
                raise CommandError(
                    f"points[{index}].{name} has {len(row)} values but points[0].{name} is "
                    "empty: expected every point or none to carry it"
                )
        return None
    for index, row in enumerate(rows):
        if len(row) != joints:
            raise CommandError(
                f"points[{index}].{name} has {len(row)} values: expected {joints} (one per "
                "joint name)"
            )
    return np.array(rows, dtype=float).reshape(len(rows), joints)


def _times(times_ns: Sequence[int]) -> np.ndarray:
    """The points' time_from_start (ns), checked: >= 0 and strictly increasing."""
    times = np.asarray(times_ns, dtype=np.int64)
    if times[0] < 0:
        raise CommandError(f"points[0].time_from_start={int(times[0]) / NS_PER_S!r} s is negative")
    steps = np.flatnonzero(np.diff(times) <= 0)
    if steps.size:
        i = int(steps[0]) + 1
        raise CommandError(
            f"points[{i}].time_from_start={int(times[i]) / NS_PER_S!r} s is not after "
            f"points[{i - 1}].time_from_start={int(times[i - 1]) / NS_PER_S!r} s: expected "
            "strictly increasing times"
        )
    return times


def require_point_count(count: int, max_points: int) -> None:
    """Refuse an empty trajectory, or one of more than ``max_points`` (``max_samples``) points."""
    if count == 0:
        raise CommandError("points=[] is empty: expected at least one point")
    if count > max_points:
        raise CommandError(
            f"points has {count} points: more than max_samples={max_points}, the bound on the "
            "cost of shaping one trajectory"
        )


def read_trajectory(
    header: tuple[int, str],
    joint_names: Sequence[str],
    points: tuple[Sequence[int], Sequence, Sequence, Sequence],
    joints: Sequence[str],
    max_points: int,
) -> TrajectoryCommand:
    """A JointTrajectory's content checked; ConfigError naming the field and the value.

    ``header`` is (stamp_ns, frame_id); ``points`` holds, per point, time_from_start (ns),
    positions, velocities and accelerations (each of the last two: every point or none;
    accelerations only with velocities). The trajectory must end at rest (zero final
    velocities and accelerations, as the controller requires by default), and hold at
    most ``max_points`` points (parameter ``max_samples``).
    """
    names = tuple(joint_names)
    columns = _names(names, tuple(joints))
    times_ns, positions, velocities, accelerations = points
    require_point_count(len(times_ns), max_points)
    times = _times(times_ns)
    count = len(names)
    knots_p = _field(positions, "positions", count, True)
    knots_v = _field(velocities, "velocities", count, False)
    knots_a = _field(accelerations, "accelerations", count, False)
    if knots_a is not None and knots_v is None:
        raise CommandError(
            "points[0].accelerations without velocities: expected velocities too (the "
            "controller's quintic needs both)"
        )
    for name, values in (("velocities", knots_v), ("accelerations", knots_a)):
        if values is not None and np.any(values[-1] != 0.0):
            joint = int(np.flatnonzero(values[-1])[0])
            raise CommandError(
                f"points[{len(times) - 1}].{name}[{joint}]={float(values[-1, joint])!r}: "
                "expected 0 (a trajectory ends at rest, as the controller requires)"
            )
    knots = Knots(times / NS_PER_S, knots_p, knots_v, knots_a)
    return TrajectoryCommand(header[0], header[1], names, columns, times, knots)


class TrajectoryShaper:
    """Shapes joint trajectories on a sample grid, each joint with its own shaper.

    Keeps the raw command it has convolved so far (one signal across replacements), so
    that a new trajectory continues it; ``max_samples`` bounds the samples per joint of
    one shaped trajectory.
    """

    def __init__(
        self,
        joints: Sequence[str],
        shapers: Sequence[DiscreteShaper],
        sample_period_s: float,
        max_samples: int,
    ) -> None:
        """A shaper for ``joints``; ``shapers`` realised at ``sample_period_s`` (one per joint)."""
        self.joints = tuple(joints)
        self.period_ns = round(sample_period_s * NS_PER_S)
        self.max_samples = max_samples
        self._shapers = tuple(shapers)
        self._pending: tuple[DiscreteShaper, ...] | None = None
        self._rest: np.ndarray | None = None  # positions (J,) before any trajectory
        self._origin_ns = 0  # time of _raw[0]
        self._raw: np.ndarray | None = None  # (M, 3, J): the raw command convolved so far
        self._end_ns = -1  # time of the last shaped sample

    @property
    def shapers(self) -> tuple[DiscreteShaper, ...]:
        """The shapers the next trajectory from rest uses."""
        return self._pending or self._shapers

    def running(self, now_ns: int) -> bool:
        """Whether the last shaped trajectory is still being executed at ``now_ns``."""
        return self._raw is not None and now_ns <= self._end_ns

    def retarget(self, shapers: Sequence[DiscreteShaper]) -> None:
        """Use ``shapers`` from the next trajectory that does not replace a running one."""
        self._pending = tuple(shapers)

    def set_rest(self, positions: Sequence[float]) -> None:
        """Where the joints are (shaper order) before the first trajectory; ignored after."""
        if self._raw is None:
            self._rest = np.asarray(positions, dtype=float)

    def shape(self, command: TrajectoryCommand, now_ns: int) -> ShapedTrajectory:
        """The shaped trajectory of ``command`` arriving at ``now_ns`` (see the module)."""
        start_ns = command.stamp_ns or now_ns
        if not self.running(now_ns) and self._pending is not None:
            self._shapers, self._pending = self._pending, None
        splice_ns = self._splice(max(start_ns, now_ns))
        history, anchor = self._history(splice_ns, command)
        due_s = (start_ns + command.times_ns - splice_ns) / NS_PER_S
        kept = np.flatnonzero(due_s > 0.0)
        if kept.size == 0:
            raise CommandError(
                f"points[{len(due_s) - 1}].time_from_start="
                f"{int(command.times_ns[-1]) / NS_PER_S!r} s is due at or before the start of "
                "shaping: every point is in the past, nothing is left to shape"
            )
        knots = _subset(command.knots, kept, due_s[kept]).with_anchor(0.0, anchor)
        longest = max(shaper.length for shaper in self._shapers)
        count = math.ceil(knots.times_s[-1] * NS_PER_S / self.period_ns - 1e-9) + longest
        if count > self.max_samples:
            raise CommandError(
                f"the trajectory lasts {knots.times_s[-1]:.6g} s, {count} samples of "
                f"sample_period_s={self.period_ns / NS_PER_S:g} with the shaper: more than "
                f"max_samples={self.max_samples}, the bound on the cost of shaping one "
                "trajectory; raise sample_period_s or max_samples, or split it"
            )
        raw = sample(knots, np.arange(count) * (self.period_ns / NS_PER_S))
        signal, shaped = self._convolve(history, raw, command.columns)
        self._raw, self._origin_ns = signal, splice_ns - len(history) * self.period_ns
        self._end_ns = splice_ns + (count - 1) * self.period_ns
        shaped.positions[-1] = command.knots.positions[-1]  # exactly the input's end
        first_ns = splice_ns - (command.stamp_ns or now_ns)
        times = first_ns + np.arange(count, dtype=np.int64) * self.period_ns
        names = command.joint_names
        return ShapedTrajectory(command.stamp_ns, command.frame_id, names, times, shaped)

    def _splice(self, at_ns: int) -> int:
        """The first instant of the raw command's grid at or after ``at_ns`` (any, if none)."""
        if self._raw is None:
            return at_ns
        steps = -((self._origin_ns - at_ns) // self.period_ns)  # ceil division
        return self._origin_ns + steps * self.period_ns

    def _history(
        self, splice_ns: int, command: TrajectoryCommand
    ) -> tuple[np.ndarray, JointSamples]:
        """The raw command before ``splice_ns`` (L-1, 3, J) and its state there (message order)."""
        longest = max(shaper.length for shaper in self._shapers)
        joints = len(self.joints)
        if self._raw is None:
            rest = self._rest
            if rest is None:  # nothing known: the joints are at the first point
                rest = np.empty(joints)
                rest[list(command.columns)] = command.knots.positions[0]
            state = np.zeros((longest, 3, joints))
            state[:, 0, :] = rest
        else:
            index = (splice_ns - self._origin_ns) // self.period_ns
            rows = np.clip(np.arange(index - longest + 1, index + 1), 0, len(self._raw) - 1)
            state = self._raw[rows]
        columns = list(command.columns)
        anchor = JointSamples(*(state[-1, channel, columns] for channel in range(3)))
        return state[:-1], anchor

    def _convolve(
        self, history: np.ndarray, raw: JointSamples, columns: tuple[int, ...]
    ) -> tuple[np.ndarray, JointSamples]:
        """The raw command (history, then ``raw``) and each commanded joint's shaped command."""
        signal = np.empty((len(history) + len(raw.positions), 3, len(self.joints)))
        signal[: len(history)] = history
        for channel, values in enumerate((raw.positions, raw.velocities, raw.accelerations)):
            signal[len(history) :, channel, columns] = values
        shaped = np.empty((len(raw.positions), 3, len(columns)))
        for column, joint in enumerate(columns):
            shaped[:, :, column] = shape_signal(self._shapers[joint], signal[:, :, joint])[
                len(history) :
            ]
        return signal, JointSamples(shaped[:, 0], shaped[:, 1], shaped[:, 2])


def _subset(knots: Knots, kept: np.ndarray, times_s: np.ndarray) -> Knots:
    """The knots at the indices ``kept``, at the times ``times_s``."""

    def part(values: np.ndarray | None) -> np.ndarray | None:
        return None if values is None else values[kept]

    return Knots(times_s, knots.positions[kept], part(knots.velocities), part(knots.accelerations))


__all__ = [
    "ShapedTrajectory",
    "TrajectoryCommand",
    "TrajectoryShaper",
    "read_trajectory",
    "require_point_count",
]
