"""The paper's reference: ramp out, wait at the target, ramp back, hold (Fig. 5).

Position, velocity and acceleration are exact at any time (the position to round-off,
and never outside the span from start to target). With ``blend_s = 0`` the corners
are sharp, as in the paper (the velocity steps, the acceleration is zero between corners);
a positive ``blend_s`` replaces each velocity step by a constant-acceleration blend centred
on the corner, which keeps the same displacement.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from shaped_control.core.errors import (
    ConfigError,
    require_finite,
    require_non_negative,
)

#: Shortest ramp, return and (non-zero) blend (s): a shorter one makes a speed or an
#: acceleration that overflows.
MIN_DURATION_S = 1e-6


@dataclass(frozen=True)
class RampWaitReturn:
    """Ramp-wait-return move of ``amplitude_m`` from ``start_m`` (all times in seconds)."""

    amplitude_m: float = 1.0
    ramp_s: float = 1.0
    wait_s: float = 3.0
    return_s: float = 1.0
    start_delay_s: float = 0.5
    hold_s: float = 3.0
    start_m: float = 0.0
    blend_s: float = 0.0

    def __post_init__(self) -> None:
        context = "the ramp-wait-return trajectory"
        require_finite("amplitude_m", self.amplitude_m, context)
        require_finite("start_m", self.start_m, context)
        for name in ("ramp_s", "return_s"):
            if not require_finite(name, getattr(self, name), context) >= MIN_DURATION_S:
                raise ConfigError(
                    f"{name}={getattr(self, name)!r} is out of range for {context}: expected "
                    f"{name} >= {MIN_DURATION_S:g}"
                )
        for name in ("wait_s", "start_delay_s", "hold_s", "blend_s"):
            require_non_negative(name, getattr(self, name), context)
        if 0.0 < self.blend_s < MIN_DURATION_S:
            raise ConfigError(
                f"blend_s={self.blend_s!r} is out of range for {context}: expected 0 (sharp "
                f"corners) or blend_s >= {MIN_DURATION_S:g}"
            )
        if self.blend_s > 0.0:
            room = min(self.ramp_s, self.return_s, self.wait_s, 2 * self.start_delay_s)
            if self.blend_s > room:
                raise ConfigError(
                    f"blend_s={self.blend_s!r} is out of range for {context}: expected "
                    f"blend_s <= {room:g} (the shortest of ramp_s, wait_s, return_s and "
                    "2 * start_delay_s, so that blends do not overlap)"
                )

    @cached_property  # a node samples once a step: the fields are frozen
    def corners_s(self) -> tuple[float, float, float, float]:
        """Times of the four velocity changes: start out, arrive, start back, arrive home."""
        out = self.start_delay_s
        arrive = out + self.ramp_s
        back = arrive + self.wait_s
        return out, arrive, back, back + self.return_s

    @property
    def duration_s(self) -> float:
        """Length of the whole cycle, final hold included."""
        return self.corners_s[3] + self.hold_s

    @property
    def target_m(self) -> float:
        """Position held during the wait."""
        return self.start_m + self.amplitude_m

    @property
    def wait_window_s(self) -> tuple[float, float]:
        """The wait phase of the unshaped reference: (arrival at the target, start of return)."""
        _, arrive, back, _ = self.corners_s
        return arrive, back

    @cached_property
    def _velocity_steps(self) -> tuple[float, float, float, float]:
        speed_out = self.amplitude_m / self.ramp_s
        speed_back = -self.amplitude_m / self.return_s
        return (speed_out, -speed_out, speed_back, -speed_back)

    def sample(self, t_s: float | np.ndarray) -> np.ndarray:
        """Position (m), velocity (m/s) and acceleration (m/s^2) at ``t_s``: shape (..., 3)."""
        if isinstance(t_s, float | int):
            return np.array(self.sample_one(float(t_s)))
        t = np.asarray(t_s, dtype=float)
        steps = self._velocity_steps
        out = np.zeros((*t.shape, 3))
        out[..., 0] = self.start_m
        for corner, dv in zip(self.corners_s, steps, strict=True):
            tau = t - corner
            position, velocity, acceleration = _blended_step(tau, self.blend_s)
            out[..., 0] += dv * position
            out[..., 1] += dv * velocity
            out[..., 2] += dv * acceleration
        np.clip(out[..., 0], *self._span, out=out[..., 0])
        return out

    @cached_property
    def _span(self) -> tuple[float, float]:
        """(lowest, highest) position, which a sample never leaves.

        The sum of four ramps drifts by round-off over time, and the analysis finds the
        wait phase by the position.
        """
        return min(self.start_m, self.target_m), max(self.start_m, self.target_m)

    def sample_one(self, t_s: float) -> tuple[float, float, float]:
        """``sample`` for one time, in plain floats (a node calls it at every step)."""
        position, velocity, acceleration = self.start_m, 0.0, 0.0
        half = 0.5 * self.blend_s
        for corner, dv in zip(self.corners_s, self._velocity_steps, strict=True):
            tau = t_s - corner
            if half == 0.0:
                if tau >= 0.0:
                    position += dv * tau
                    velocity += dv
            elif tau >= half:
                position += dv * tau
                velocity += dv
            elif tau > -half:
                position += dv * (tau + half) ** 2 / (2 * self.blend_s)
                velocity += dv * (tau + half) / self.blend_s
                acceleration += dv / self.blend_s
        low, high = self._span
        return min(max(position, low), high), velocity, acceleration


def _blended_step(tau: np.ndarray, blend_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integral, value and derivative of a unit velocity step at tau = 0, blended over blend_s."""
    if blend_s == 0.0:
        after = tau >= 0.0
        return np.where(after, tau, 0.0), after.astype(float), np.zeros_like(tau)
    half = 0.5 * blend_s
    inside = (tau > -half) & (tau < half)
    rise = np.clip((tau + half) / blend_s, 0.0, 1.0)
    integral = np.where(tau <= -half, 0.0, np.where(inside, (tau + half) ** 2 / (2 * blend_s), tau))
    return integral, rise, np.where(inside, 1.0 / blend_s, 0.0)
