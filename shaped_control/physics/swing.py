"""Payload swing: how much is left after a move, its frequency, and a shaper that follows it.

``residual_swing`` is the largest horizontal excursion of the payload from its mean over a
window after the move (the same window for every shaper compared). ``damped_frequency``
measures the swing from the payload truth alone (upward zero crossings), for checking what
identification found from the joints. ``LengthFollowingShaper`` shapes a stream for a
cable whose length changes (hoisting): the frequency follows the pendulum law
wn(L) = wn_0 sqrt(L_0 / L) from one commissioned point (wn_0 measured at L_0), and each
impulse of the shaper is placed at its phase of the swing (the integral of the damped
frequency), so the shaper stretches and shrinks with the cable. No ROS import.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from shaped_control.core.errors import ConfigError, require_positive
from shaped_control.core.identify import Identification, IdentifiedMode
from shaped_control.core.shapers import design_shaper


def residual_swing(position: np.ndarray, window: np.ndarray) -> float:
    """Largest distance (m) of the payload's horizontal ``position`` (n, 1 to 3) from its mean.

    ``window``: a boolean mask of the samples after the move (the same for every run).
    """
    part = np.asarray(position, dtype=float).reshape(len(window), -1)[window]
    if not len(part):
        raise ConfigError("window selects no sample: nothing to measure the swing on")
    return float(np.max(np.linalg.norm(part - part.mean(axis=0), axis=1)))


def damped_frequency(t_s: np.ndarray, signal: np.ndarray) -> float:
    """The damped frequency (rad/s) of an oscillating ``signal`` from its upward zero crossings.

    The crossings of the signal minus its mean are interpolated linearly; the frequency is
    2 pi over their mean spacing. Raises ConfigError with fewer than three crossings.
    """
    t = np.asarray(t_s, dtype=float)
    s = np.asarray(signal, dtype=float) - float(np.mean(signal))
    up = np.flatnonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))
    if up.size < 3:
        raise ConfigError(f"the signal crosses its mean upward {up.size} times: expected >= 3")
    crossings = t[up] - s[up] * (t[up + 1] - t[up]) / (s[up + 1] - s[up])
    return 2.0 * math.pi / float(np.mean(np.diff(crossings)))


def dominant_mode(identification: Identification, signal: str = "effort") -> IdentifiedMode:
    """The structural mode with the largest amplitude in ``signal``: the swing to cancel.

    Raises ConfigError if identification found no structural mode.
    """
    modes = [mode for mode in identification.structural if signal in mode.detections]
    if not modes:
        raise ConfigError(f"no structural mode was identified in {signal}: nothing to shape")
    return max(modes, key=lambda mode: mode.detections[signal].amplitude)


class LengthFollowingShaper:
    """A streaming shaper whose impulses follow the swing's phase while the cable changes.

    A shaper's impulses sit at fixed phases of the mode (ZV: 0 and pi of the damped swing;
    ZVD: 0, pi, 2 pi). With a cable of changing length the damped frequency wd(t) changes,
    so each impulse is placed where the accumulated phase integral of wd is its phase
    behind now: output(t) = sum_j A_j input(t_j) with phase(t) - phase(t_j) = phi_j. At a
    constant length this is the shaper itself. ``name``, ``wn_rad_s`` and ``zeta`` design
    the shaper (amplitudes and phases) at ``length_m``; wd follows the pendulum law
    wn(L) = wn_0 sqrt(L_0 / L). ``dt_s``: the sample period.
    """

    def __init__(
        self, name: str, wn_rad_s: float, zeta: float, *, length_m: float, dt_s: float
    ) -> None:
        shaper = design_shaper(name, wn_rad_s, zeta)
        self.wn_rad_s, self.length_m = wn_rad_s, require_positive("length_m", length_m)
        self.dt_s = require_positive("dt_s", dt_s, "a length-following shaper")
        self._damping = math.sqrt(1.0 - zeta**2)
        wd = wn_rad_s * self._damping
        self.amplitudes = shaper.amplitudes
        self.phases = tuple(time_s * wd for time_s in shaper.times_s)
        self._phase = 0.0
        self._phases: list[float] = []  # accumulated phase of each sample kept ...
        self._inputs: list[float] = []  # ... and the input then

    def wn_at(self, length_m: float) -> float:
        """The swing frequency (rad/s) at ``length_m`` by the pendulum law."""
        return self.wn_rad_s * math.sqrt(self.length_m / require_positive("length_m", length_m))

    def step(self, value: float, length_m: float) -> float:
        """Shape one input sample taken with a cable of ``length_m``."""
        self._phases.append(self._phase)
        self._inputs.append(float(value))
        out = 0.0
        for amplitude, phase in zip(self.amplitudes, self.phases, strict=True):
            out += amplitude * self._input_at(self._phase - phase)
        self._phase += self.wn_at(length_m) * self._damping * self.dt_s
        self._trim()
        return out

    def _input_at(self, phase: float) -> float:
        """The input when the accumulated phase was ``phase`` (the first input before it)."""
        phases, inputs = self._phases, self._inputs
        at = bisect.bisect_right(phases, phase)
        if at == 0:
            return inputs[0]
        if at == len(phases):
            return inputs[-1]
        weight = (phase - phases[at - 1]) / (phases[at] - phases[at - 1])
        return inputs[at - 1] + weight * (inputs[at] - inputs[at - 1])

    def _trim(self) -> None:
        """Forget the samples that no impulse can reach any more (keep one before the last)."""
        oldest = self._phase - self.phases[-1]
        keep = bisect.bisect_right(self._phases, oldest) - 1
        if keep > len(self._phases) // 2:
            del self._phases[:keep], self._inputs[:keep]
