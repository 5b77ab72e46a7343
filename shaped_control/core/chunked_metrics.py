"""The metrics of ``core.metrics`` from signals read a chunk at a time (a long recording).

A run of an hour at 1 kHz is 3.6 million samples: its signals need not be in memory at
once. ``ChunkedSignals`` hands them out in chunks, in sample order; the functions here
measure them as ``compare_metrics`` and ``compute_metrics`` do, with the same per-element
laws (``deflection``, ``deviation``, ``at_limit``, the window test ``within``, the wait
phase's tolerance): the references are read twice for the wait phase (its target first,
then the longest stay there), then every signal once. Maxima, counts and the window are
exact; the root mean squares are summed chunk by chunk with a power-of-two scale (as
``reduce_steps`` does) and equal the whole-array ones to a few ulps. The median sample
step (for the saturated milliseconds) is the one array of the run's length kept, 8 bytes
a sample.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from typing import NamedTuple, Protocol

import numpy as np

from shaped_control.core.compiled_loop import widened
from shaped_control.core.errors import ConfigError, require_non_negative
from shaped_control.core.metrics import (
    DEFAULT_SETTLE_S,
    EffortMetrics,
    MassMetrics,
    Metrics,
    ResidualMetrics,
    RunSignals,
    SharedWindow,
    WaitPhase,
    _near,
    _reduced_rms,
    _runs,
    _window,
    at_limit,
    deflection,
    deviation,
    within,
)


class ChunkedSignals(Protocol):
    """A run's signals, a chunk at a time: each chunk a RunSignals of its samples, in order."""

    umax_n: float
    has_command: bool  # each chunk's command_n is an array (else None)

    def __len__(self) -> int:
        """The run's samples."""

    def chunks(self) -> Iterator[RunSignals]:
        """The run's samples in chunks, in order (a new pass each call)."""


class _Stay(NamedTuple):
    """A run of samples at the target: its first and last index, the first with shaped there."""

    first: int
    last: int
    arrived: int  # -1: the shaped reference never got there in it
    times: tuple[float, float, float]  # t of first, last, arrived (NaN if not)


def _target(run: ChunkedSignals) -> tuple[float, float, float, float]:
    """The raw reference's start and farthest point from it; the first and last sample time."""
    start = first_t = last_t = math.nan
    farthest, target = -1.0, math.nan
    for chunk in run.chunks():
        raw = np.asarray(chunk.raw_pos, dtype=float)
        if math.isnan(start):
            start, first_t = float(raw[0]), float(chunk.t_s[0])
        distance = np.abs(raw - start)
        k = int(np.argmax(distance))
        if distance[k] > farthest:  # the first farthest, as np.argmax of the whole
            farthest, target = float(distance[k]), float(raw[k])
        last_t = float(chunk.t_s[-1])
    return start, target, first_t, last_t


def _stays(run: ChunkedSignals, target: float, scale: float) -> Iterator[_Stay]:
    """Every run of samples where the raw reference sits at ``target``, in order."""
    offset, open_stay = 0, None
    for chunk in run.chunks():
        t = np.asarray(chunk.t_s, dtype=float)
        at = _near(np.asarray(chunk.raw_pos, dtype=float), target, scale)
        there = np.flatnonzero(at & _near(np.asarray(chunk.shaped_pos, dtype=float), target, scale))
        starts, ends = _runs(at)
        if open_stay is not None and not (starts.size and starts[0] == 0):
            yield open_stay
            open_stay = None
        for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
            stay = open_stay if s == 0 and open_stay is not None else None
            if stay is None:
                stay = _Stay(offset + s, offset + s, -1, (float(t[s]), math.nan, math.nan))
            if stay.arrived < 0:
                inside = there[(there >= s) & (there <= e)]
                if inside.size:
                    j = int(inside[0])
                    stay = stay._replace(arrived=offset + j, times=(*stay.times[:2], float(t[j])))
            stay = stay._replace(last=offset + e, times=(stay.times[0], float(t[e]), stay.times[2]))
            open_stay = None
            if e == len(t) - 1:
                open_stay = stay
            else:
                yield stay
        offset += len(t)
    if open_stay is not None:
        yield open_stay


def chunked_wait_phase(run: ChunkedSignals) -> tuple[WaitPhase, float, float]:
    """``wait_phase`` of a chunked run, and its first and last sample time (s)."""
    start, target, first_t, last_t = _target(run)
    scale = max(abs(target - start), 1e-12)
    span = f"the signals span {first_t:.3f} to {last_t:.3f} s"
    longest = None
    for stay in _stays(run, target, scale):
        if longest is None or stay.last - stay.first > longest.last - longest.first:
            longest = stay
    if longest is None or abs(target - start) <= 1e-12:
        raise ConfigError(
            f"the reference never leaves its start ({span}): no wait phase to measure"
        )
    if longest.arrived < 0:
        raise ConfigError(
            f"the shaped reference never reaches the target during the wait phase ({span}; "
            "did the run end before the shaper finished?)"
        )
    arrived_s, end_s, finished_s = longest.times
    return WaitPhase(target, arrived_s, finished_s, end_s), first_t, last_t


def _squares(acc: tuple[float, float, float], values: np.ndarray) -> tuple[float, float, float]:
    """``acc`` (largest |value|, power-of-two scale, sum of scaled squares) with ``values``.

    ``compiled_loop.folded`` a chunk at once: the scale keeps every scaled |value| below 1.
    """
    if not values.size:
        return acc
    size = np.abs(values)
    largest, scale, squares = widened(*acc, float(np.max(size)))
    scaled = size * scale
    return largest, scale, squares + float(np.dot(scaled, scaled))


class _Fold:
    """The running metrics of one run over its chunks (see ``chunked_measure``)."""

    def __init__(self, samples: int) -> None:
        self.errors = [(0.0, 1.0, 0.0)] * 4  # x1 - raw, x1 - shaped, x2 - raw, x2 - shaped
        self.peaks = [-math.inf, -math.inf]  # |effort| and |command|
        self.deflected = self.deviated = -math.inf
        self.inside = self.common = self.limited = 0
        self.steps = np.empty(max(samples - 1, 0))
        self.filled = 0
        self.last_t = math.nan

    def add(self, chunk: RunSignals, window: SharedWindow, target: float, umax: float) -> None:
        """Fold one chunk in."""
        t, raw, shaped, p1, p2, u = (
            np.asarray(getattr(chunk, name), dtype=float)
            for name in ("t_s", "raw_pos", "shaped_pos", "x1", "x2", "effort_n")
        )
        steps = np.diff(t if math.isnan(self.last_t) else np.concatenate(([self.last_t], t)))
        self.steps[self.filled : self.filled + steps.size] = steps
        self.filled += steps.size
        self.last_t = float(t[-1])
        residual = within(t, window.residual_s)
        if residual.any():
            self.deflected = max(
                self.deflected, float(np.max(deflection(p1[residual], p2[residual])))
            )
            self.deviated = max(self.deviated, float(np.max(deviation(p2[residual], target))))
            self.inside += int(np.count_nonzero(residual))
        common = within(t, window.duration_s)
        if not common.any():
            return
        p1, p2, raw, shaped, u = p1[common], p2[common], raw[common], shaped[common], u[common]
        for j, error in enumerate((p1 - raw, p1 - shaped, p2 - raw, p2 - shaped)):
            self.errors[j] = _squares(self.errors[j], error)
        self.peaks[0] = max(self.peaks[0], float(np.max(np.abs(u))))
        if chunk.command_n is not None:
            command = np.asarray(chunk.command_n, dtype=float)[common]
            self.peaks[1] = max(self.peaks[1], float(np.max(np.abs(command))))
        self.limited += int(np.count_nonzero(at_limit(u, umax)))
        self.common += int(np.count_nonzero(common))

    def mass(self, first: int) -> MassMetrics:
        """The tracking errors of a mass: its two error folds from index ``first``."""
        raw, shaped = self.errors[first], self.errors[first + 1]
        return MassMetrics(
            rms_error=_reduced_rms(*raw, self.common),
            max_error=raw[0],
            rms_error_shaped=_reduced_rms(*shaped, self.common),
            max_error_shaped=shaped[0],
        )


def chunked_measure(run: ChunkedSignals, phase: WaitPhase, window: SharedWindow) -> Metrics:
    """The metrics of a chunked run in ``window``, as ``metrics._measure`` of the whole."""
    fold = _Fold(len(run))
    first_t = last_t = math.nan
    for chunk in run.chunks():
        if math.isnan(first_t):
            first_t = float(chunk.t_s[0])
        fold.add(chunk, window, phase.target, run.umax_n)
        last_t = float(chunk.t_s[-1])
    opens, closes = window.residual_s
    if not fold.inside or not fold.common:
        raise ConfigError(
            f"the run ({first_t:.3f} to {last_t:.3f} s) has no sample in the shared window "
            f"{opens:.3f} to {closes:.3f} s"
        )
    dt = float(np.median(fold.steps, overwrite_input=True)) if fold.steps.size else 0.0
    return Metrics(
        m1=fold.mass(0),
        m2=fold.mass(2),
        residual=ResidualMetrics(fold.deflected, fold.deviated, window_s=(opens, closes)),
        effort=EffortMetrics(
            peak=fold.peaks[0],
            peak_command=fold.peaks[1] if run.has_command else None,
            saturated_ms=1e3 * dt * fold.limited,
            saturated_fraction=fold.limited / fold.common,
        ),
        shaper_delay_s=phase.finished_s - phase.arrived_s,
        duration_s=window.duration_s,
    )


def chunked_compare_metrics(
    runs: Mapping[str, ChunkedSignals], settle_s: float = DEFAULT_SETTLE_S
) -> dict[str, Metrics]:
    """``compare_metrics`` of chunked runs: one shared window, one common duration."""
    if not runs:
        raise ConfigError("no runs to measure: expected at least one")
    require_non_negative("settle_s", settle_s, "the residual window")
    for run in runs.values():
        if len(run) < 2:
            raise ConfigError("signals must be 1-D arrays of one length (at least 2 samples)")
    phases = {name: chunked_wait_phase(run) for name, run in runs.items()}
    window = _window(list(phases.values()), settle_s)
    return {name: chunked_measure(run, phases[name][0], window) for name, run in runs.items()}


def chunked_compute_metrics(run: ChunkedSignals, settle_s: float = DEFAULT_SETTLE_S) -> Metrics:
    """``compute_metrics`` of a chunked run: its own residual window, its whole length."""
    return chunked_compare_metrics({"run": run}, settle_s)["run"]
