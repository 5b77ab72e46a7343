"""The JointTrajectoryController's sampling rules, vectorised: where a trajectory is at time t.

ros2_controllers' ``joint_trajectory_controller`` (``trajectory.cpp``) interpolates each
segment between two points by what both points carry:

- positions only: linear (the velocity is the segment's slope, the acceleration 0);
- positions and velocities: cubic (position and velocity continuous at the points);
- positions, velocities and accelerations: quintic (acceleration continuous too).

Before the first point the controller interpolates, with the same rule, from the state it
had when the trajectory arrived (``Knots.with_anchor``); at and after the last point it
commands the last point as it is. Times here are seconds from the trajectory's start (a
header stamp of zero means "now", which the caller resolves). Plain numpy: no ROS import.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from shaped_control.core.errors import ConfigError


class Interpolation(enum.Enum):
    """The spline the controller uses for a trajectory, by what its points carry."""

    LINEAR = "linear"  # positions only
    CUBIC = "cubic"  # positions and velocities
    QUINTIC = "quintic"  # positions, velocities and accelerations


@dataclass(frozen=True)
class JointSamples:
    """Positions, velocities and accelerations of J joints at m times: arrays (m, J)."""

    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


@dataclass(frozen=True, eq=False)
class Knots:
    """A trajectory's points as arrays: times_s (n,) strictly increasing, values (n, J).

    ``velocities`` and ``accelerations`` are None when the points do not carry them
    (accelerations only together with velocities, as the controller needs for a quintic).
    """

    times_s: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None

    def __post_init__(self) -> None:
        """Check shapes and the order of the times (the callers check the values)."""
        times, positions = np.asarray(self.times_s, float), np.asarray(self.positions, float)
        if times.ndim != 1 or positions.shape[:1] != times.shape or positions.ndim != 2:
            raise ConfigError(
                f"knots of shape times {times.shape}, positions {positions.shape} are invalid: "
                "expected (n,) and (n, joints)"
            )
        if times.size == 0 or np.any(np.diff(times) <= 0.0):
            raise ConfigError("knot times must be non-empty and strictly increasing")
        if self.accelerations is not None and self.velocities is None:
            raise ConfigError("knots with accelerations need velocities (a quintic uses both)")
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "positions", positions)
        for name in ("velocities", "accelerations"):
            values = getattr(self, name)
            if values is not None:
                values = np.asarray(values, float)
                if values.shape != positions.shape:
                    raise ConfigError(
                        f"knot {name} of shape {values.shape} differ from positions "
                        f"{positions.shape}"
                    )
                object.__setattr__(self, name, values)

    @property
    def interpolation(self) -> Interpolation:
        """The spline of every segment, by what the points carry."""
        if self.velocities is None:
            return Interpolation.LINEAR
        return Interpolation.CUBIC if self.accelerations is None else Interpolation.QUINTIC

    def with_anchor(self, time_s: float, state: JointSamples) -> Knots:
        """These knots after the state ``state`` (arrays (J,)) at ``time_s``, before them.

        As the controller's point before the trajectory: the segment from it to the first
        point uses the degree the points carry (fields they do not carry are dropped).
        """
        if time_s >= self.times_s[0]:
            raise ConfigError(
                f"an anchor at {time_s!r} s must come before the first point at "
                f"{self.times_s[0]!r} s"
            )

        def joined(first: np.ndarray, rest: np.ndarray | None) -> np.ndarray | None:
            return None if rest is None else np.vstack((np.asarray(first, float)[None], rest))

        return Knots(
            np.concatenate(([time_s], self.times_s)),
            joined(state.positions, self.positions),
            joined(state.velocities, self.velocities),
            joined(state.accelerations, self.accelerations),
        )


def sample(knots: Knots, times_s: np.ndarray) -> JointSamples:
    """The controller's command at ``times_s`` (m,): arrays (m, J).

    Inside a segment [t_i, t_i+1) the spline of ``knots.interpolation``; at or after the
    last point that point (velocities and accelerations 0 where it has none); before the
    first point the first point likewise (give the knots an anchor for the controller's
    interpolation from its state before the trajectory).
    """
    t = np.asarray(times_s, float)
    n = knots.positions.shape[0]
    zeros = np.zeros_like(knots.positions)
    p = knots.positions
    v = zeros if knots.velocities is None else knots.velocities
    a = zeros if knots.accelerations is None else knots.accelerations
    index = np.searchsorted(knots.times_s, t, side="right") - 1
    held = (index < 0) | (index >= n - 1)
    ends = np.where(index < 0, 0, n - 1)
    positions = np.where(held[:, None], p[ends], 0.0)
    velocities = np.where(held[:, None], v[ends], 0.0)
    accelerations = np.where(held[:, None], a[ends], 0.0)
    inside = np.flatnonzero(~held)
    if inside.size:
        segment = index[inside]
        span = (knots.times_s[segment + 1] - knots.times_s[segment])[:, None]
        tau = (t[inside] - knots.times_s[segment])[:, None]
        start = (p[segment], v[segment], a[segment])
        end = (p[segment + 1], v[segment + 1], a[segment + 1])
        coefficients = _coefficients(knots.interpolation, start, end, span)
        positions[inside], velocities[inside], accelerations[inside] = _evaluate(coefficients, tau)
    return JointSamples(positions, velocities, accelerations)


State = tuple[np.ndarray, np.ndarray, np.ndarray]


def _coefficients(kind: Interpolation, start: State, end: State, span: np.ndarray) -> np.ndarray:
    """Polynomial coefficients c0..c5 of each segment, shape (6, m, J), as trajectory.cpp's."""
    p0, v0, a0 = start
    p1, v1, a1 = end
    c = np.zeros((6, *p0.shape))
    c[0] = p0
    if kind is Interpolation.LINEAR:
        c[1] = (p1 - p0) / span
        return c
    c[1] = v0
    if kind is Interpolation.CUBIC:
        c[2] = (-3.0 * p0 + 3.0 * p1 - 2.0 * v0 * span - v1 * span) / span**2
        c[3] = (2.0 * p0 - 2.0 * p1 + v0 * span + v1 * span) / span**3
        return c
    s2 = span**2
    c[2] = 0.5 * a0
    c[3] = (
        -20.0 * p0 + 20.0 * p1 - 3.0 * a0 * s2 + a1 * s2 - 12.0 * v0 * span - 8.0 * v1 * span
    ) / (2.0 * span**3)
    c[4] = (
        30.0 * p0 - 30.0 * p1 + 3.0 * a0 * s2 - 2.0 * a1 * s2 + 16.0 * v0 * span + 14.0 * v1 * span
    ) / (2.0 * span**4)
    c[5] = (-12.0 * p0 + 12.0 * p1 - a0 * s2 + a1 * s2 - 6.0 * v0 * span - 6.0 * v1 * span) / (
        2.0 * span**5
    )
    return c


def _evaluate(c: np.ndarray, tau: np.ndarray) -> State:
    """Position, velocity and acceleration of the polynomials ``c`` at ``tau`` (s)."""
    powers = [np.ones_like(tau)]
    for _ in range(5):
        powers.append(powers[-1] * tau)
    t = powers
    position = sum(t[k] * c[k] for k in range(6))
    velocity = sum(k * t[k - 1] * c[k] for k in range(1, 6))
    acceleration = sum(k * (k - 1) * t[k - 2] * c[k] for k in range(2, 6))
    return position, velocity, acceleration


__all__ = ["Interpolation", "JointSamples", "Knots", "sample"]
