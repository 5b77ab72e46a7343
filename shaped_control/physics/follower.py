"""A joint trajectory follower, as a JointTrajectoryController with a PID on effort tracks.

The trajectory is a list of points (time from start, positions, optionally velocities and
accelerations) per joint, interpolated by the controller's own rules (core/
jtc_interpolation: linear with positions only, cubic with velocities, quintic with
accelerations too); before the first point the desired state is the first point, after the
last it is held. Each joint's effort is a PID on the position error with the velocity error
as its derivative: u = kp e + ki integral(e) + kd (v_desired - v), clipped to
+-effort_limit. ``replace`` takes a new trajectory while one runs as the controller does:
the points due before now are dropped, and the segment to the first point left starts
from the measured state (the controller's default, not interpolating from the desired
state). No ROS import.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shaped_control.core.errors import ConfigError
from shaped_control.core.jtc_interpolation import JointSamples, Knots, sample


@dataclass(frozen=True)
class PidGains:
    """One joint's gains (SI: N m/rad, N m/(rad s), N m s/rad) and effort limit (N m)."""

    kp: float
    kd: float
    ki: float = 0.0
    effort_limit: float = np.inf


class TrajectoryFollower:
    """Track a multi-joint trajectory with one PID per joint (see the module docstring)."""

    def __init__(self, gains: Sequence[PidGains], dt_s: float) -> None:
        self.gains = tuple(gains)
        self.dt_s = dt_s
        self._kp = np.array([g.kp for g in self.gains])
        self._kd = np.array([g.kd for g in self.gains])
        self._ki = np.array([g.ki for g in self.gains])
        self._limit = np.array([g.effort_limit for g in self.gains])
        self._integral = np.zeros(len(self.gains))
        self._knots = Knots(np.zeros(1), np.zeros((1, len(self.gains))))

    def set_trajectory(
        self,
        times_s: Sequence[float],
        positions: np.ndarray,
        velocities: np.ndarray | None = None,
    ) -> None:
        """Follow the points ``positions`` (m, joints) at ``times_s`` (strictly increasing)."""
        times = np.asarray(times_s, dtype=float)
        points = np.asarray(positions, dtype=float).reshape(len(times), -1)
        if points.shape[1] != len(self.gains) or not np.all(np.diff(times) > 0):
            raise ConfigError(
                f"trajectory of shape {points.shape} at times {times.size}: expected one "
                f"position per joint ({len(self.gains)}) and strictly increasing times"
            )
        self._knots = Knots(times, points, velocities)

    def replace(self, knots: Knots, start_s: float, now_s: float, state: JointSamples) -> int:
        """Follow ``knots`` (times from ``start_s``) from ``now_s`` on, as the controller does.

        ``state``: the measured positions and velocities (J,) now. The points due before
        max(now, start) are dropped; if the first point left is later, the segment to it
        starts from ``state`` there. Returns how many points were dropped; ConfigError if
        every point is in the past (the controller rejects such a trajectory).
        """
        begin_s = max(now_s, start_s)
        due_s = start_s + knots.times_s
        kept = np.flatnonzero(due_s >= begin_s)
        if kept.size == 0:
            raise ConfigError(
                f"the last point is due at t={due_s[-1]:.6f} s, before now (t={now_s:.6f} s): "
                "every point is in the past, the trajectory is rejected"
            )

        def part(values: np.ndarray | None) -> np.ndarray | None:
            return None if values is None else values[kept]

        future = Knots(due_s[kept], knots.positions[kept], part(knots.velocities),
                       part(knots.accelerations))  # fmt: skip
        if future.times_s[0] > begin_s:
            future = future.with_anchor(begin_s, state)
        self._knots = future
        return int(kept[0])

    @property
    def final_positions(self) -> np.ndarray:
        """The trajectory's last point."""
        return self._knots.positions[-1].copy()

    @property
    def end_s(self) -> float:
        """When the trajectory's last point is due (s)."""
        return float(self._knots.times_s[-1])

    def desired(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired positions and velocities at ``t_s``."""
        samples = sample(self._knots, np.array([t_s]))
        return samples.positions[0], samples.velocities[0]

    def effort(self, t_s: float, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """The efforts (one per joint) for the measured ``position`` and ``velocity`` at ``t_s``."""
        wanted, rate = self.desired(t_s)
        error = wanted - position
        self._integral += error * self.dt_s
        command = self._kp * error + self._ki * self._integral + self._kd * (rate - velocity)
        return np.clip(command, -self._limit, self._limit)
