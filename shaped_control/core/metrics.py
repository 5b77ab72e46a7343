"""Metrics of a run, computed from sampled signals alone (the same code for live and bags).

Tracking errors are measured against the unshaped reference for both masses over the whole
cycle, as the paper does. The residual vibration of mass 2 is measured in the wait phase,
from the moment the shaped reference has arrived at the target (the shaper has finished)
plus ``settle_s``, to the start of the return: max |x2 - x1| (the deflection of the hidden
mode) and max |x2 - target|. The wait phase and the target are found in the references
themselves, so a bag needs no side information.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from shaped_control.core.errors import ConfigError, require_non_negative

#: Default wait after the shaper has finished before the residual window opens (s). The
#: paper's PID loop has a 6.6 rad/s pole pair with zeta 0.36 (time constant 0.42 s): its
#: own transient, which no shaper for the hidden mode can remove, has died down by then.
DEFAULT_SETTLE_S = 0.5


@dataclass(frozen=True)
class MassMetrics:
    """Tracking error of one mass against the unshaped reference (m)."""

    rms_error: float
    max_error: float


@dataclass(frozen=True)
class ResidualMetrics:
    """Mass 2 in the residual window: mode deflection and distance to the target (m)."""

    residual_vibration: float
    residual_deviation: float
    window_s: tuple[float, float]


@dataclass(frozen=True)
class EffortMetrics:
    """Actuator use: peak |u| (N) and the fraction of samples at the limit."""

    peak: float
    saturated_fraction: float


@dataclass(frozen=True)
class Metrics:
    """All the metrics of one run."""

    m1: MassMetrics
    m2: MassMetrics
    residual: ResidualMetrics
    effort: EffortMetrics

    def to_dict(self) -> dict[str, dict[str, object]]:
        """The JSON layout of `simulate --json` and `analyze --json`."""
        m2 = {**asdict(self.m2), **asdict(self.residual)}
        m2["window_s"] = list(self.residual.window_s)
        return {"m1": asdict(self.m1), "m2": m2, "effort": asdict(self.effort)}


def wait_window(
    t_s: np.ndarray, raw_pos: np.ndarray, shaped_pos: np.ndarray
) -> tuple[float, float, float]:
    """(target, window start, window end) of the wait phase, found in the references.

    The target is the raw reference's farthest point from its start; the wait phase is the
    longest run of samples where the raw reference sits there; the shaper has finished at
    the first sample of it where the shaped reference has arrived too.
    """
    start = raw_pos[0]
    farthest = int(np.argmax(np.abs(raw_pos - start)))
    target = float(raw_pos[farthest])
    scale = max(abs(target - start), 1e-12)
    at_target = np.abs(raw_pos - target) <= 1e-9 * scale
    span = f"the signals span {t_s[0]:.3f} to {t_s[-1]:.3f} s"
    if not at_target.any() or abs(target - start) <= 1e-12:
        raise ConfigError(
            f"the reference never leaves its start ({span}): no wait phase to measure"
        )
    first, last = _longest_run(at_target)
    arrived = np.abs(shaped_pos[first : last + 1] - target) <= 1e-9 * scale
    if not arrived.any():
        raise ConfigError(
            f"the shaped reference never reaches the target during the wait phase ({span}; "
            "did the run end before the shaper finished?)"
        )
    finished = first + int(np.argmax(arrived))
    return target, float(t_s[finished]), float(t_s[last])


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    """First and last index of the longest run of True in ``mask``."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    starts, ends = edges[::2], edges[1::2] - 1
    longest = int(np.argmax(ends - starts))
    return int(starts[longest]), int(ends[longest])


@dataclass(frozen=True)
class RunSignals:
    """The sampled signals the metrics need, all of one length n (SI units)."""

    t_s: np.ndarray
    raw_pos: np.ndarray  # unshaped reference position
    shaped_pos: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    effort_n: np.ndarray
    umax_n: float


def compute_metrics(signals: RunSignals, settle_s: float = DEFAULT_SETTLE_S) -> Metrics:
    """Metrics of one run from its sampled signals."""
    names = ("t_s", "raw_pos", "shaped_pos", "x1", "x2", "effort_n")
    arrays = [np.asarray(getattr(signals, name), dtype=float) for name in names]
    t, raw, shaped, p1, p2, u = arrays
    if len({a.shape for a in arrays}) != 1 or t.ndim != 1 or t.size < 2:
        raise ConfigError("signals must be 1-D arrays of one length (at least 2 samples)")
    umax_n = signals.umax_n
    require_non_negative("settle_s", settle_s, "the residual window")
    target, finished, end = wait_window(t, raw, shaped)
    opens = finished + settle_s
    window = (t >= opens - 1e-12) & (t <= end)
    if not window.any():
        raise ConfigError(
            f"the residual window is empty: the shaper finishes at {finished:.3f} s, plus "
            f"settle_s={settle_s:g} s, after the wait ends at {end:.3f} s"
        )
    e1, e2 = p1 - raw, p2 - raw
    return Metrics(
        m1=MassMetrics(_rms(e1), float(np.max(np.abs(e1)))),
        m2=MassMetrics(_rms(e2), float(np.max(np.abs(e2)))),
        residual=ResidualMetrics(
            residual_vibration=float(np.max(np.abs(p2[window] - p1[window]))),
            residual_deviation=float(np.max(np.abs(p2[window] - target))),
            window_s=(opens, end),
        ),
        effort=EffortMetrics(
            peak=float(np.max(np.abs(u))),
            saturated_fraction=float(np.mean(np.abs(u) >= umax_n * (1.0 - 1e-12))),
        ),
    )


def _rms(values: np.ndarray) -> float:
    """Root mean square, scaled by the largest value so that squares cannot overflow."""
    largest = float(np.max(np.abs(values))) if values.size else 0.0
    if largest == 0.0 or not np.isfinite(largest):
        return largest
    return largest * float(np.sqrt(np.mean((values / largest) ** 2)))
