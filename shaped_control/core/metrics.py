"""Metrics of runs, computed from sampled signals alone (the same code for live and bags).

Runs that are compared are measured on one footing (``compare_metrics``):

- the residual window is shared. It opens when the longest shaper among the runs has
  finished (its shaped reference has arrived at the target), plus ``settle_s`` (default
  0), and closes when the earliest wait phase ends. In it: the deflection of the hidden
  mode max |x2 - x1| and the tool's distance to the target max |x2 - target|;
- tracking errors, effort and saturation cover a common duration: from the first sample
  to the end of the shortest run. Tracking errors are given against the unshaped and
  against the shaped reference;
- saturation is given in milliseconds and as a fraction of that duration, and the peak
  of the command before any clamp beside the peak of the effort applied;
- each run's shaper cost is its delay: when its shaped reference arrives at the target,
  less when the raw reference did.

The wait phase and the target are found in the references themselves, so a bag needs
no side information. ``compute_metrics`` measures one run alone (its own window).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from shaped_control.core.compiled_loop import (
    REDUCED_COLUMNS,
    at_limit,
    deflection,
    deviation,
    reduced_sample,
    reduction_row,
    store_reduction,
)
from shaped_control.core.errors import ConfigError, require_non_negative

#: Default wait after the longest shaper has finished before the residual window opens
#: (s). Zero: the window starts where the last shaped move is complete, so no run is
#: measured while another is still moving. A larger value leaves the feedback's own
#: transient out (the paper's PID loop: 6.6 rad/s, zeta 0.36, time constant 0.42 s).
DEFAULT_SETTLE_S = 0.0
#: A sample this close outside a window (s) is in it: times are rounded.
WINDOW_SLACK_S = 1e-12


@dataclass(frozen=True)
class MassMetrics:
    """Tracking error of one mass over the common duration (m).

    ``rms_error`` and ``max_error`` are against the unshaped reference (the paper's
    measure), the ``_shaped`` ones against the shaped reference (the feedback's own
    tracking, apart from the delay that the shaper adds to the move).
    """

    rms_error: float
    max_error: float
    rms_error_shaped: float
    max_error_shaped: float


@dataclass(frozen=True)
class ResidualMetrics:
    """Mass 2 in the residual window: mode deflection and distance to the target (m)."""

    residual_vibration: float  # max |x2 - x1|
    residual_deviation: float  # max |x2 - target|
    window_s: tuple[float, float]


@dataclass(frozen=True)
class EffortMetrics:
    """Actuator use over the common duration.

    ``peak``: max |u| applied (N); ``peak_command``: max |command| before any clamp (N),
    None when the run does not record it; ``saturated_ms`` and ``saturated_fraction``:
    the time at the limit, and its share of the common duration.
    """

    peak: float
    peak_command: float | None
    saturated_ms: float
    saturated_fraction: float


@dataclass(frozen=True)
class Metrics:
    """All the metrics of one run, in the window and duration it was compared on."""

    m1: MassMetrics
    m2: MassMetrics
    residual: ResidualMetrics
    effort: EffortMetrics
    shaper_delay_s: float  # the shaper's time cost in this run
    duration_s: tuple[float, float]  # the common duration the errors and effort cover

    def to_dict(self) -> dict[str, object]:
        """The JSON layout of `simulate --json`, `analyze --json` and the run folders."""
        m2 = {**asdict(self.m2), **asdict(self.residual)}
        m2["window_s"] = list(self.residual.window_s)
        return {
            "m1": asdict(self.m1),
            "m2": m2,
            "effort": asdict(self.effort),
            "shaper_delay_s": self.shaper_delay_s,
            "duration_s": list(self.duration_s),
        }


@dataclass(frozen=True)
class RunSignals:
    """The sampled signals the metrics need, all of one length n (SI units).

    ``command_n``: the controller's command before any clamp (None if not recorded).
    """

    t_s: np.ndarray
    raw_pos: np.ndarray  # unshaped reference position
    shaped_pos: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    effort_n: np.ndarray
    umax_n: float
    command_n: np.ndarray | None = None


@dataclass(frozen=True)
class WaitPhase:
    """What a run's references say about its wait phase (times in s, target in m)."""

    target: float
    arrived_s: float  # the raw reference reaches the target
    finished_s: float  # the shaped reference has arrived too: the shaper has finished
    end_s: float  # the raw reference leaves the target (the return starts)


@dataclass(frozen=True)
class SharedWindow:
    """Where compared runs are measured: residual window and common duration (s)."""

    residual_s: tuple[float, float]
    duration_s: tuple[float, float]


def wait_phase(t_s: np.ndarray, raw_pos: np.ndarray, shaped_pos: np.ndarray) -> WaitPhase:
    """The wait phase of a run, found in its references.

    The target is the raw reference's farthest point from its start; the wait phase is the
    longest run of samples where the raw reference sits there; the shaper has finished at
    the first sample of it where the shaped reference has arrived too.
    """
    start = raw_pos[0]
    farthest = int(np.argmax(np.abs(raw_pos - start)))
    target = float(raw_pos[farthest])
    scale = max(abs(target - start), 1e-12)
    at_target = _near(raw_pos, target, scale)
    span = f"the signals span {t_s[0]:.3f} to {t_s[-1]:.3f} s"
    if not at_target.any() or abs(target - start) <= 1e-12:
        raise ConfigError(
            f"the reference never leaves its start ({span}): no wait phase to measure"
        )
    first, last = _longest_run(at_target)
    arrived = _near(shaped_pos[first : last + 1], target, scale)
    if not arrived.any():
        raise ConfigError(
            f"the shaped reference never reaches the target during the wait phase ({span}; "
            "did the run end before the shaper finished?)"
        )
    finished = first + int(np.argmax(arrived))
    return WaitPhase(target, float(t_s[first]), float(t_s[finished]), float(t_s[last]))


def _near(values: np.ndarray, target: float, scale: float) -> np.ndarray:
    """Whether each value sits at ``target``: within 1e-9 of the move's size ``scale``."""
    return np.abs(values - target) <= 1e-9 * scale


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and last index of each run of True in ``mask``, in order."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return edges[::2], edges[1::2] - 1


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    """First and last index of the longest run of True in ``mask``."""
    starts, ends = _runs(mask)
    longest = int(np.argmax(ends - starts))
    return int(starts[longest]), int(ends[longest])


_NAMES = ("t_s", "raw_pos", "shaped_pos", "x1", "x2", "effort_n")


def _arrays(signals: RunSignals) -> list[np.ndarray]:
    """The signals as float arrays, checked to be 1-D, of one length, 2 samples or more."""
    arrays = [np.asarray(getattr(signals, name), dtype=float) for name in _NAMES]
    if signals.command_n is not None:
        arrays.append(np.asarray(signals.command_n, dtype=float))
    t = arrays[0]
    if len({a.shape for a in arrays}) != 1 or t.ndim != 1 or t.size < 2:
        raise ConfigError("signals must be 1-D arrays of one length (at least 2 samples)")
    return arrays


def shared_window(runs: Sequence[RunSignals], settle_s: float = DEFAULT_SETTLE_S) -> SharedWindow:
    """The window that compared runs share; the same whatever order they come in."""
    if not runs:
        raise ConfigError("no runs to measure: expected at least one")
    require_non_negative("settle_s", settle_s, "the residual window")
    phases = []
    for run in runs:
        t, raw, shaped = _arrays(run)[:3]
        phases.append((wait_phase(t, raw, shaped), float(t[0]), float(t[-1])))
    return _window(phases, settle_s)


def _window(phases: Sequence[tuple[WaitPhase, float, float]], settle_s: float) -> SharedWindow:
    """The shared window of runs given by their wait phase, first and last sample time."""
    opens = max(phase.finished_s for phase, _, _ in phases) + settle_s
    closes = min(phase.end_s for phase, _, _ in phases)
    if opens > closes + 1e-12:
        raise ConfigError(
            f"the residual window is empty: the last shaper finishes at "
            f"{opens - settle_s:.3f} s, plus settle_s={settle_s:g} s, after the earliest wait "
            f"ends at {closes:.3f} s"
        )
    start = max(first for _, first, _ in phases)
    end = min(last for _, _, last in phases)
    return SharedWindow(residual_s=(opens, closes), duration_s=(start, end))


def compare_metrics(
    runs: Mapping[str, RunSignals], settle_s: float = DEFAULT_SETTLE_S
) -> dict[str, Metrics]:
    """Metrics of each run, all in one shared window and over one common duration."""
    window = shared_window(list(runs.values()), settle_s)
    return {name: _measure(signals, window) for name, signals in runs.items()}


def compute_metrics(signals: RunSignals, settle_s: float = DEFAULT_SETTLE_S) -> Metrics:
    """Metrics of one run alone: its own residual window and its whole length."""
    return _measure(signals, shared_window([signals], settle_s))


def within(t_s: np.ndarray, span_s: tuple[float, float]) -> np.ndarray:
    """The samples inside ``span_s`` (a window or duration), WINDOW_SLACK_S forgiven."""
    return (t_s >= span_s[0] - WINDOW_SLACK_S) & (t_s <= span_s[1] + WINDOW_SLACK_S)


def _measure(signals: RunSignals, window: SharedWindow) -> Metrics:
    arrays = _arrays(signals)
    t, raw, shaped, p1, p2, u = arrays[:6]
    phase = wait_phase(t, raw, shaped)
    opens, closes = window.residual_s
    residual = within(t, window.residual_s)
    first, last = window.duration_s
    common = within(t, window.duration_s)
    if not residual.any() or not common.any():
        raise ConfigError(
            f"the run ({t[0]:.3f} to {t[-1]:.3f} s) has no sample in the shared window "
            f"{opens:.3f} to {closes:.3f} s"
        )
    limited = at_limit(u[common], signals.umax_n)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    command = arrays[6][common] if signals.command_n is not None else None
    return Metrics(
        m1=_mass(p1[common], raw[common], shaped[common]),
        m2=_mass(p2[common], raw[common], shaped[common]),
        residual=ResidualMetrics(
            residual_vibration=float(np.max(deflection(p1[residual], p2[residual]))),
            residual_deviation=float(np.max(deviation(p2[residual], phase.target))),
            window_s=(opens, closes),
        ),
        effort=EffortMetrics(
            peak=float(np.max(np.abs(u[common]))),
            peak_command=None if command is None else float(np.max(np.abs(command))),
            saturated_ms=1e3 * dt * int(np.count_nonzero(limited)),
            saturated_fraction=float(np.mean(limited)),
        ),
        shaper_delay_s=phase.finished_s - phase.arrived_s,
        duration_s=(first, last),
    )


def _mass(position: np.ndarray, raw: np.ndarray, shaped: np.ndarray) -> MassMetrics:
    against_raw, against_shaped = position - raw, position - shaped
    return MassMetrics(
        rms_error=_rms(against_raw),
        max_error=float(np.max(np.abs(against_raw))),
        rms_error_shaped=_rms(against_shaped),
        max_error_shaped=float(np.max(np.abs(against_shaped))),
    )


def reduction(before: float, after: float) -> float | None:
    """The fraction of ``before`` that ``after`` removes (None when there is nothing)."""
    return None if before <= 0.0 else 1.0 - after / before


def _rms(values: np.ndarray) -> float:
    """Root mean square, scaled by the largest value so that squares cannot overflow."""
    largest = float(np.max(np.abs(values))) if values.size else 0.0
    if largest == 0.0 or not np.isfinite(largest):
        return largest
    return largest * float(np.sqrt(np.mean((values / largest) ** 2)))


def reduce_steps(  # noqa: PLR0917
    k0: int, k1: int, base: int, ends: np.ndarray, rows: np.ndarray, states: np.ndarray,
    effort: np.ndarray, command: np.ndarray, raw: np.ndarray, shaped: np.ndarray,
    umax: np.ndarray, residual: np.ndarray, target: np.ndarray, reduced: np.ndarray,
) -> None:  # fmt: skip
    """Fold steps k0..k1-1 of each run b (stored at k - base) below ``ends[b]`` into ``reduced[b]``.

    ``states`` (B, n, 4), ``effort`` and ``command`` (B, n): the runs' chunk; ``raw`` and
    ``shaped`` (R, steps): the reference positions, run b follows row ``rows[b]``;
    ``residual`` (B, 2): the steps of each one's residual window; ``reduced`` (B,
    REDUCED_COLUMNS), zeros but the scales (1) before the first chunk. Every run is folded
    in step order.
    """
    for b in range(states.shape[0]):
        row, low, high = rows[b], residual[b, 0], residual[b, 1]
        acc = reduction_row(reduced, b)
        for k in range(k0, min(k1, ends[b])):
            i = k - base
            acc = reduced_sample(
                acc, states[b, i, 0], states[b, i, 2], effort[b, i], command[b, i],
                raw[row, k], shaped[row, k], umax[b], target[b], low <= k < high,
            )  # fmt: skip
        store_reduction(reduced, b, acc)


def new_reduction(runs: int) -> np.ndarray:
    """The rows of ``reduce_steps`` before any sample: zeros, scales 1."""
    reduced = np.zeros((runs, REDUCED_COLUMNS))
    reduced[:, [1, 4, 7, 10]] = 1.0
    return reduced


def _reduced_rms(
    largest: np.ndarray, scale: np.ndarray, squares: np.ndarray, n: np.ndarray
) -> list[float]:
    """The root mean squares from running reductions, as ``_rms`` (to a few ulps)."""
    with np.errstate(all="ignore"):
        rms = np.sqrt(squares / n) / scale
    return np.where((largest == 0.0) | ~np.isfinite(largest), largest, rms).tolist()


def median_steps(t_s: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """For each end, ``np.median(np.diff(t_s[:end]))`` (the step ``_measure`` takes), exactly.

    The steps of sample times take a few distinct values (their rounding): the median of a
    prefix is read from how many of each it holds, not by sorting it again for each of the
    many lengths at which the runs of a batch end. ``ends`` are at least 2.
    """
    values, codes = np.unique(np.diff(t_s), return_inverse=True)
    lengths, which = np.unique(ends - 1, return_inverse=True)
    held = np.stack(
        [np.searchsorted(np.flatnonzero(codes == v), lengths) for v in range(values.size)], axis=1
    ).cumsum(axis=1)  # (lengths, values): how many of the smallest v+1 values each prefix holds
    lower = values[np.argmax(held > (lengths[:, None] - 1) // 2, axis=1)]
    upper = values[np.argmax(held > lengths[:, None] // 2, axis=1)]
    # an even count: numpy's mean of the two middle values; odd: the middle one
    return np.where(lengths % 2 == 0, (lower + upper) / 2, upper)[which]


def reduced_metrics(
    reduced: np.ndarray,
    shaper_delay_s: Sequence[float],
    residual_s: Sequence[tuple[float, float]],
    t_s: np.ndarray,
    ends: np.ndarray,
) -> list[Metrics]:
    """The metrics of each run from its row of ``reduce_steps`` (its whole length measured).

    ``reduced`` (B, REDUCED_COLUMNS); ``shaper_delay_s``, ``residual_s``: each run's shaper
    delay and residual window (s); ``t_s`` the sample times, of which run b has the first
    ``ends[b]``. Equal to ``compute_metrics`` of each whole trace, the root mean squares to
    a few ulps (summed in step order, not pairwise). Computed over the batch at once.
    """
    r, n = reduced, reduced[:, 18]
    if ends.min() < 2:
        raise ConfigError("signals must be 1-D arrays of one length (at least 2 samples)")
    empty = np.flatnonzero(r[:, 17] == 0)
    if empty.size:
        b = int(empty[0])
        raise ConfigError(
            f"the run ({t_s[0]:.3f} to {t_s[ends[b] - 1]:.3f} s) has no sample in the shared "
            f"window {residual_s[b][0]:.3f} to {residual_s[b][1]:.3f} s"
        )
    rms = [_reduced_rms(r[:, j], r[:, j + 1], r[:, j + 2], n) for j in (0, 3, 6, 9)]
    peaks = [r[:, j].tolist() for j in (0, 3, 6, 9, 12, 13, 15, 16)]
    saturated_ms = (1e3 * median_steps(t_s, ends) * r[:, 14]).tolist()
    fraction = (r[:, 14] / n).tolist()
    first, last = float(t_s[0]), t_s[ends - 1].tolist()
    return [
        Metrics(
            MassMetrics(rms[0][b], peaks[0][b], rms[1][b], peaks[1][b]),
            MassMetrics(rms[2][b], peaks[2][b], rms[3][b], peaks[3][b]),
            ResidualMetrics(peaks[6][b], peaks[7][b], residual_s[b]),
            EffortMetrics(peaks[4][b], peaks[5][b], saturated_ms[b], fraction[b]),
            shaper_delay_s[b],
            (first, last[b]),
        )
        for b in range(len(r))
    ]
