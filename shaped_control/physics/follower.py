"""A joint trajectory follower, as a JointTrajectoryController with a PID on effort tracks.

The trajectory is a list of points (time from start, positions, optionally velocities)
per joint; between points it is interpolated as the controller does: linearly when the
points carry positions only, by cubic Hermite splines when they carry velocities too.
Before the first point the desired state is the first point, after the last it is held.
Each joint's effort is a PID on the position error with the velocity error as its
derivative: u = kp e + ki integral(e) + kd (v_desired - v), clipped to +-effort_limit.
No ROS import.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shaped_control.core.errors import ConfigError


@dataclass(frozen=True)
class PidGains:
    """One joint's gains (SI: N m/rad, N m/(rad s), N m s/rad) and effort limit (N m)."""

    kp: float
    kd: float
    ki: float = 0.0
    effort_limit: float = np.inf


def _hermite(s: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Cubic Hermite basis (p0, h v0, p1, h v1) at s in [0, 1], and its derivative in s."""
    s2, s3 = s * s, s * s * s
    basis = (2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2)
    slope = (6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s)
    return basis, slope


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
        self._times = np.zeros(1)
        self._positions = np.zeros((1, len(self.gains)))
        self._velocities: np.ndarray | None = None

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
        self._times, self._positions = times, points
        self._velocities = None if velocities is None else np.asarray(velocities, float)

    @property
    def final_positions(self) -> np.ndarray:
        """The trajectory's last point."""
        return self._positions[-1].copy()

    def desired(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired positions and velocities at ``t_s``."""
        times, points = self._times, self._positions
        if t_s <= times[0] or len(times) == 1:
            return points[0].copy(), np.zeros(points.shape[1])
        if t_s >= times[-1]:
            return points[-1].copy(), np.zeros(points.shape[1])
        i = int(np.searchsorted(times, t_s, side="right")) - 1
        h = times[i + 1] - times[i]
        s = (t_s - times[i]) / h
        if self._velocities is None:
            return points[i] + s * (points[i + 1] - points[i]), (points[i + 1] - points[i]) / h
        basis, slope = _hermite(s)
        p0, p1 = points[i], points[i + 1]
        v0, v1 = self._velocities[i] * h, self._velocities[i + 1] * h
        position = basis[0] * p0 + basis[1] * v0 + basis[2] * p1 + basis[3] * v1
        velocity = (slope[0] * p0 + slope[1] * v0 + slope[2] * p1 + slope[3] * v1) / h
        return position, velocity

    def effort(self, t_s: float, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """The efforts (one per joint) for the measured ``position`` and ``velocity`` at ``t_s``."""
        wanted, rate = self.desired(t_s)
        error = wanted - position
        self._integral += error * self.dt_s
        command = self._kp * error + self._ki * self._integral + self._kd * (rate - velocity)
        return np.clip(command, -self._limit, self._limit)
