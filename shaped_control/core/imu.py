"""The optional accelerometer on the tool (mass 2): the printer-style route to its mode.

It reads the tool's acceleration along the axis of motion, exactly from the plant's state
(x2'' = (-k2 (x2 - x1) - b2 (v2 - v1)) / m2), plus seeded Gaussian noise. Mounted flat, it
also reads gravity on its z axis, as a real accelerometer does (REP 145). It is off by
default: no machine of the paper has one, and identification needs none.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shaped_control.core.errors import require_non_negative
from shaped_control.core.plant import TwoMassParams

#: Standard gravity (m/s^2), read on the accelerometer's z axis.
GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class ImuModel:
    """Whether the tool carries an accelerometer, and its noise (std, m/s^2)."""

    imu_enabled: bool = False
    imu_noise_m_s2: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        require_non_negative("imu_noise_m_s2", self.imu_noise_m_s2, "the accelerometer")


def tool_acceleration(params: TwoMassParams, state: np.ndarray) -> np.ndarray:
    """Exact acceleration of mass 2 (m/s^2) in ``state`` rows [x1, v1, x2, v2]."""
    x = np.asarray(state, dtype=float)
    stretch = x[..., 2] - x[..., 0]
    rate = x[..., 3] - x[..., 1]
    return -(params.k2_n_m * stretch + params.b2_n_s_m * rate) / params.m2_kg


class Accelerometer:
    """Reads the tool's acceleration with noise; its own seeded stream (not the sensor's).

    One call per sample (the plant node) and one call for many samples (offline) draw
    the same noise, so both give the same readings.
    """

    def __init__(self, model: ImuModel, params: TwoMassParams) -> None:
        self.model = model
        self.params = params
        self._rng = np.random.default_rng((model.seed, 1))

    def measure(self, state: np.ndarray) -> np.ndarray:
        """Acceleration along the motion (m/s^2) for each state row (a scalar for one)."""
        reading = tool_acceleration(self.params, state)
        if self.model.imu_noise_m_s2:
            reading = reading + self.model.imu_noise_m_s2 * self._rng.standard_normal(
                np.shape(reading)
            )
        return reading
