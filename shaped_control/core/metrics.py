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

import functools
import math
import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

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


def deflection(x1: Any, x2: Any) -> Any:
    """|x2 - x1|, the hidden mode's deflection (m); floats or arrays."""
    return abs(x2 - x1)


def deviation(x2: Any, target: float) -> Any:
    """|x2 - target|, the tool's distance to the target (m); floats or arrays."""
    return abs(x2 - target)


def at_limit(effort: Any, umax: float) -> Any:
    """Whether the effort applied is at the limit ``umax`` (a hair of rounding forgiven)."""
    return abs(effort) >= umax * (1.0 - 1e-12)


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


#: Columns of a running reduction (``reduce_steps``), one row per run: for the errors of
#: x1 and x2 against the raw and the shaped reference, the largest |error|, a power of two
#: that scales it below 1 and the sum of the scaled squares; the peak effort and command;
#: the samples at the limit; the largest deflection and deviation in the residual window;
#: the samples in it; the samples.
REDUCED_COLUMNS = 19

#: The running reduction of one run, as the columns of REDUCED_COLUMNS.
Reduced = tuple[float, ...]


def _folded(largest: float, scale: float, squares: float, value: float) -> Reduced:
    """|value| folded into a running largest and sum of squares scaled by ``scale``.

    The scale is a power of two (exact, no rounding) kept so that every scaled |value| is
    below 1: the squares cannot overflow. NaN stays the largest once seen, as in np.max.
    """
    size = abs(value)
    largest, scale, squares = _widened(largest, scale, squares, size)
    term = size * scale
    return largest, scale, squares + term * term


def _widened(largest: float, scale: float, squares: float, size: float) -> Reduced:
    """The running largest, scale and scaled squares once a magnitude ``size`` is seen.

    Its own square is not added. A larger ``size`` that the scale would bring to 1 or
    more takes a power of two below it, and the squares are rescaled exactly.
    """
    if size > largest or math.isnan(size):
        largest = size
        if size * scale >= 1.0 and math.isfinite(size):
            wider = math.ldexp(1.0, -math.frexp(size)[1])
            squares *= (wider / scale) ** 2
            scale = wider
    return largest, scale, squares


def _largest(largest: float, value: float) -> float:
    """The larger of the two, NaN as np.max has it: once seen, it stays."""
    return value if value > largest or math.isnan(value) else largest


def _step(  # noqa: PLR0917
    acc: Reduced, x1: float, x2: float, u: float, command: float, raw: float, shaped: float,
    umax: float, target: float, windowed: bool,
) -> Reduced:  # fmt: skip
    """``acc`` with one more sample of a run (in its residual window if ``windowed``)."""
    deflected, deviated, inside = acc[15], acc[16], acc[17]
    if windowed:
        deflected = _largest(deflected, deflection(x1, x2))
        deviated = _largest(deviated, deviation(x2, target))
        inside += 1.0
    return (
        _folded(acc[0], acc[1], acc[2], x1 - raw)
        + _folded(acc[3], acc[4], acc[5], x1 - shaped)
        + _folded(acc[6], acc[7], acc[8], x2 - raw)
        + _folded(acc[9], acc[10], acc[11], x2 - shaped)
        + (_largest(acc[12], abs(u)), _largest(acc[13], abs(command)))
        + (acc[14] + (1.0 if at_limit(u, umax) else 0.0), deflected, deviated, inside)
        + (acc[18] + 1.0,)
    )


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
        r, row, low, high = reduced[b], rows[b], residual[b, 0], residual[b, 1]
        acc = (
            r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11], r[12],
            r[13], r[14], r[15], r[16], r[17], r[18],
        )  # fmt: skip
        for k in range(k0, min(k1, ends[b])):
            i = k - base
            acc = _step(
                acc, states[b, i, 0], states[b, i, 2], effort[b, i], command[b, i],
                raw[row, k], shaped[row, k], umax[b], target[b], low <= k < high,
            )  # fmt: skip
        for j in range(REDUCED_COLUMNS):
            r[j] = acc[j]


def new_reduction(runs: int) -> np.ndarray:
    """The rows of ``reduce_steps`` before any sample: zeros, scales 1."""
    reduced = np.zeros((runs, REDUCED_COLUMNS))
    reduced[:, [1, 4, 7, 10]] = 1.0
    return reduced


@functools.cache
def compiled_reduction() -> Callable[..., None]:
    """``reduce_steps`` compiled by numba, or as it is without numba.

    Without the GIL (threads over slices of a batch run it side by side), cached on disk
    (renewed when this file changes), no fastmath; the metric functions above are compiled
    into it, so each is written once.
    """
    try:
        import numba  # noqa: PLC0415 (seconds to import: only a compiled reduction needs it)
    except ImportError:
        return reduce_steps
    names = dict(globals())
    for function in (_folded, _widened, _largest, _step, deflection, deviation, at_limit):
        code = function.__code__
        names[function.__name__] = numba.njit(inline="always")(
            types.FunctionType(code, names, function.__name__)
        )
    function = types.FunctionType(reduce_steps.__code__, names, "reduce_steps")
    return numba.njit(cache=True, nogil=True)(function)


def _reduced_rms(largest: float, scale: float, squares: float, n: float) -> float:
    """The root mean square from a running reduction, as ``_rms`` (to a few ulps)."""
    if largest == 0.0 or not np.isfinite(largest):
        return largest
    return math.sqrt(squares / n) / scale


def reduced_metrics(
    reduced: np.ndarray,
    phase: WaitPhase,
    residual_s: tuple[float, float],
    t_s: np.ndarray,
    dt: float,
) -> Metrics:
    """The metrics of one run from its row of ``reduce_steps`` (its whole length measured).

    ``t_s``: the run's sample times, ``dt`` the median of their steps. Equal to
    ``compute_metrics`` of the whole trace, the root mean squares to a few ulps (summed in
    step order, not pairwise).
    """
    r, n = reduced, reduced[18]
    if t_s.size < 2:
        raise ConfigError("signals must be 1-D arrays of one length (at least 2 samples)")
    if r[17] == 0:
        raise ConfigError(
            f"the run ({t_s[0]:.3f} to {t_s[-1]:.3f} s) has no sample in the shared window "
            f"{residual_s[0]:.3f} to {residual_s[1]:.3f} s"
        )
    masses = [
        MassMetrics(
            rms_error=_reduced_rms(r[j], r[j + 1], r[j + 2], n),
            max_error=float(r[j]),
            rms_error_shaped=_reduced_rms(r[j + 3], r[j + 4], r[j + 5], n),
            max_error_shaped=float(r[j + 3]),
        )
        for j in (0, 6)
    ]
    return Metrics(
        m1=masses[0],
        m2=masses[1],
        residual=ResidualMetrics(float(r[15]), float(r[16]), window_s=residual_s),
        effort=EffortMetrics(
            peak=float(r[12]),
            peak_command=float(r[13]),
            saturated_ms=1e3 * dt * int(r[14]),
            saturated_fraction=float(r[14] / n),
        ),
        shaper_delay_s=phase.finished_s - phase.arrived_s,
        duration_s=(float(t_s[0]), float(t_s[-1])),
    )
