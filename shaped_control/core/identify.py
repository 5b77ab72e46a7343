"""Identify the lightly damped modes of a run from the free responses it recorded.

Method: multi-channel matrix pencil, refined by variable projection. Wherever the shaped
reference is constant and the effort inside the actuator limit (a quiet segment: the wait
after a move), the closed loop is autonomous, so every signal of it is a sum of damped
exponentials with the closed loop's poles: the effort, the measured x1 and an optional
accelerometer on the tool alike. Each segment of each signal is low-passed by an FIR
filter (which keeps the poles: it has none of its own) and decimated to the band of
interest; one matrix pencil over all of them (stacked Hankel rows) gives poles shared by
every signal; a nonlinear least-squares fit of those poles (each signal and segment with
its own amplitudes, solved linearly) refines them and gives their covariance, hence the
uncertainty of each frequency and damping ratio.

A mode is *detected* in a signal when its amplitude is at least DETECTABILITY_THRESHOLD
times that amplitude's standard error (from the fit's residual: the signal's noise floor);
a mode seen in no signal is dropped, and refitted without, so noise never makes a mode.
A mode is *structural* when the model of the measured mass cannot explain it: at the
mode's pole s, the force the measured mass feels beyond the effort, H = (m1 s^2 + b1 s +
k1) X - U (X and U: the mode's complex amplitudes in x1 and in the effort), is a large
share of the effort (UNEXPLAINED_THRESHOLD). A mode of the loop itself moves mass 1 as its
own model says (H near 0); a hidden mass pushing back on mass 1 is exactly H, and a stiff
controller spends the effort cancelling it while x1 stays flat (H near -U).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
import scipy.signal

from shaped_control.core.errors import ConfigError, require_positive
from shaped_control.core.formatting import estimate, number
from shaped_control.core.imu import Accelerometer
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import SimResult

#: A mode is detected in a signal when its amplitude is this many standard errors.
DETECTABILITY_THRESHOLD = 10.0
#: Structural when the force the measured mass's model cannot explain is at least this
#: share of the mode's effort (the paper's plant: loop modes 2.5-4 %, the hidden mass 49-100 %
#: with PID or SMC, nominal or mistuned).
UNEXPLAINED_THRESHOLD = 0.2
#: Lightly damped: damping ratios up to this are reported (heavier ones are trend terms).
MAX_ZETA = 0.7
#: Shortest quiet segment used (s): a free response needs a few periods.
MIN_SEGMENT_S = 1.0
#: A wait of which at least this share is left out (the effort at the limit) is named.
NOTED_SHARE = 0.05
#: Default top of the band searched (rad/s): 16 Hz, above the commissioning move's
#: useful excitation; raise it for stiffer machines.
DEFAULT_MAX_WN_RAD_S = 100.0
#: Decimated sample rate, as a multiple of the band's top frequency.
OVERSAMPLING = 5.0
#: Most poles a fit starts from.
MAX_ORDER = 16
#: A pair within this relative distance of k times a mode's frequency (k = 2 to
#: MAX_HARMONIC; the pair weaker, or a loop pair of a structural mode) is a harmonic of it:
#: nonlinear feedback (the SMC's switching terms, a clamp) distorts a ringing mode, and a
#: distortion product is not a mode of the machine.
HARMONIC_TOLERANCE = 0.01
MAX_HARMONIC = 10
#: ... or within this many standard errors of k times it (the two frequencies' errors).
HARMONIC_SIGMAS = 3.0
#: Most evaluations of one refinement (it converges in tens when the poles are real ones).
MAX_EVALUATIONS = 200
#: Bound of the fit's log decays: far beyond any mode, short of overflow.
LOG_DECAY_LIMIT = 30.0
#: A mode whose frequency is known worse than this (relative standard error) is not one.
MAX_RELATIVE_STD = 0.05
#: A damping ratio below this is a sustained oscillation (a limit cycle, a disturbance).
MIN_ZETA = 1e-4
#: The signals a run can hold, with their units.
UNITS = {"effort": "N", "x1": "m", "imu": "m/s^2"}


class IdentifyError(ConfigError):
    """The run cannot be identified (too short, too quiet): the message says why."""


@dataclass(frozen=True)
class MassModel:
    """The model of the measured mass the feedback is designed on: m1 x'' = u - k1 x - b1 x'."""

    m1_kg: float
    k1_n_m: float
    b1_n_s_m: float

    def impedance(self, s: complex) -> complex:
        """Force per displacement of the measured mass alone at the complex frequency s."""
        return self.m1_kg * s * s + self.b1_n_s_m * s + self.k1_n_m


@dataclass(frozen=True)
class IdentificationSignals:
    """What identification reads from a run, sampled at t_s (a uniform grid).

    ``effort`` (N, the controller's command) and ``x1`` (m, as measured) are what any
    machine has; ``imu`` (m/s^2, an accelerometer on the tool) is optional.
    """

    t_s: np.ndarray
    shaped_pos: np.ndarray
    effort: np.ndarray
    x1: np.ndarray
    umax_n: float
    mass: MassModel
    imu: np.ndarray | None = None
    notes: tuple[str, ...] = ()  # what reading the signals changed (resampled, say)

    @classmethod
    def of_simulation(cls, result: SimResult, scenario: Scenario) -> IdentificationSignals:
        """The signals of an offline run, as the graph would record them.

        The accelerometer (if the scenario's plant has one) reads the simulated states with
        the plant node's model and noise stream.
        """
        plant = scenario.plant
        imu = None
        if scenario.imu.imu_enabled:
            imu = Accelerometer(scenario.imu, plant).measure(result.state)
        return cls(
            t_s=result.t_s,
            shaped_pos=result.shaped[:, 0],
            effort=result.effort_n,
            x1=result.measured[:, 0],
            umax_n=scenario.umax_n,
            mass=MassModel(plant.m1_kg, plant.k1_n_m, plant.b1_n_s_m),
            imu=imu,
        )

    def channels(self) -> dict[str, np.ndarray]:
        """Every signal present, by name."""
        found = {"effort": self.effort, "x1": self.x1}
        if self.imu is not None:
            found["imu"] = self.imu
        return found


@dataclass(frozen=True)
class Detection:
    """One mode in one signal: amplitude at the segments' start, its standard error."""

    amplitude: float
    standard_error: float

    @property
    def detectability(self) -> float:
        """Amplitude over its standard error (a signal-to-noise ratio of the mode)."""
        return self.amplitude / self.standard_error if self.standard_error > 0 else math.inf

    @property
    def detected(self) -> bool:
        """Whether the mode stands out of this signal's noise by the threshold."""
        return self.detectability >= DETECTABILITY_THRESHOLD


@dataclass(frozen=True)
class IdentifiedMode:
    """A lightly damped mode: frequency, damping, their standard errors, what saw it."""

    wn_rad_s: float
    zeta: float
    wn_std: float
    zeta_std: float
    kind: str  # "structural", "loop", or "unclassified" (effort or x1 not used)
    unexplained: float | None  # |H| / |U|: the share the measured mass's model cannot explain
    detections: dict[str, Detection]

    @property
    def seen_in(self) -> list[str]:
        """The signals in which the mode is detected."""
        return [name for name, d in self.detections.items() if d.detected]

    def to_dict(self) -> dict[str, object]:
        """JSON layout of one mode."""
        return {
            "wn_rad_s": self.wn_rad_s,
            "zeta": self.zeta,
            "wn_std_rad_s": self.wn_std,
            "zeta_std": self.zeta_std,
            "kind": self.kind,
            "unexplained_share": self.unexplained,
            "seen_in": self.seen_in,
            "signals": {
                name: {
                    "amplitude": d.amplitude,
                    "standard_error": d.standard_error,
                    "detectability": d.detectability,
                    "detected": d.detected,
                    "unit": UNITS[name],
                }
                for name, d in self.detections.items()
            },
        }


@dataclass(frozen=True)
class ChannelReport:
    """What one signal offered: its noise floor and the smallest mode it could show."""

    noise_rms: float  # residual of the fit, at the decimated rate
    detection_limit: float  # amplitude a steady mode needs to be detected (same unit)
    flat: bool  # the signal never changes in the quiet segments (quantisation?)


@dataclass(frozen=True)
class Harmonic:
    """A fitted pair at an integer multiple of an identified mode: a distortion product."""

    wn_rad_s: float
    zeta: float
    wn_std: float
    multiple: int
    of: IdentifiedMode

    def statement(self) -> str:
        """One sentence: what it is a harmonic of, and how close."""
        return (
            f"harmonic at {estimate(self.wn_rad_s, self.wn_std)} rad/s (zeta {self.zeta:.4f}): "
            f"{self.multiple} x the {self.of.kind} mode at "
            f"{estimate(self.of.wn_rad_s, self.of.wn_std)} rad/s "
            f"(= {number(self.multiple * self.of.wn_rad_s)}), a "
            "distortion product of the nonlinear feedback (switching terms, a clamp), no mode"
        )

    def to_dict(self) -> dict[str, object]:
        """JSON layout of one harmonic."""
        return {
            "wn_rad_s": self.wn_rad_s,
            "zeta": self.zeta,
            "wn_std_rad_s": self.wn_std,
            "multiple": self.multiple,
            "of_wn_rad_s": self.of.wn_rad_s,
            "of_kind": self.of.kind,
        }


@dataclass(frozen=True)
class Identification:
    """The modes found in a run and how they were found.

    ``band_rad_s`` is the band searched (two periods of the longest quiet segment up to
    the top asked for); ``notes`` say what of the run was left out or changed, and why;
    ``dropped`` the lightly damped pairs fitted in the band but too weak to count.
    """

    modes: list[IdentifiedMode]
    rejected: list[tuple[float, str]]  # (wn, why): oscillations found that are not modes
    segments_s: list[tuple[float, float]]
    channels: dict[str, ChannelReport]
    band_rad_s: tuple[float, float]
    sample_s: float  # the decimated period the fit ran at
    harmonics: list[Harmonic] = field(default_factory=list)
    dropped: list[tuple[float, float, str]] = field(default_factory=list)  # wn, score, why
    notes: list[str] = field(default_factory=list)
    fit: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = field(
        default_factory=dict, repr=False
    )  # per signal, per segment: (t, decimated data, fitted model), for the figure

    @property
    def structural(self) -> list[IdentifiedMode]:
        """The modes no model of the measured mass explains: what a shaper must cancel."""
        return [m for m in self.modes if m.kind == "structural"]

    def statements(self) -> list[str]:
        """Plain sentences: what was found, what was not, with the numbers that show it."""
        lines = list(self.notes)
        for mode in self.modes:
            seen = ", ".join(mode.seen_in)
            hidden = [
                f"{name} ({d.detectability:.1f} < {DETECTABILITY_THRESHOLD:g})"
                for name, d in mode.detections.items()
                if not d.detected
            ]
            line = (
                f"{mode.kind} mode at {estimate(mode.wn_rad_s, mode.wn_std)} rad/s, zeta "
                f"{estimate(mode.zeta, mode.zeta_std)}, seen in {seen}"
            )
            if hidden:
                line += "; not detectable in " + ", ".join(hidden)
            lines.append(line)
        lines += [h.statement() for h in self.harmonics]
        lines += [f"{wn:.3f} rad/s is not a mode: {why}" for wn, why in self.rejected]
        if not self.structural and self.dropped:
            wn, _, why = max(self.dropped, key=lambda d: d[1])
            lines.append(f"strongest pair fitted in the band and dropped: {wn:.3f} rad/s, {why}")
        if not self.structural:
            limits = ", ".join(
                f"{name} {r.detection_limit:.3g} {UNITS[name]}"
                + (" (flat: it never changes)" if r.flat else "")
                for name, r in self.channels.items()
            )
            low, high = self.band_rad_s
            longest = max(b - a for a, b in self.segments_s)
            lines.append(
                f"no structural mode detectable between {low:.2f} and {high:.1f} rad/s (the "
                f"band searched: from two periods of the longest quiet segment, {longest:.2f} "
                f"s): a mode needs an amplitude of at least {limits} to stand out of the noise"
            )
        return lines

    def to_dict(self) -> dict[str, object]:
        """JSON layout of the whole identification."""
        return {
            "modes": [m.to_dict() for m in self.modes],
            "rejected": [{"wn_rad_s": wn, "why": why} for wn, why in self.rejected],
            "harmonics": [h.to_dict() for h in self.harmonics],
            "dropped": [
                {"wn_rad_s": wn, "detectability": score, "why": why}
                for wn, score, why in self.dropped
            ],
            "notes": list(self.notes),
            "structural": [m.to_dict() for m in self.structural],
            "segments_s": [list(s) for s in self.segments_s],
            "band_rad_s": list(self.band_rad_s),
            "signals": {
                name: {
                    "noise_rms": r.noise_rms,
                    "detection_limit": r.detection_limit,
                    "flat": r.flat,
                    "unit": UNITS[name],
                }
                for name, r in self.channels.items()
            },
            "detectability_threshold": DETECTABILITY_THRESHOLD,
            "unexplained_threshold": UNEXPLAINED_THRESHOLD,
            "statements": self.statements(),
        }


def _runs(mask: np.ndarray) -> list[slice]:
    """The stretches where ``mask`` is True, as slices."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [slice(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _waits_and_free(signals: IdentificationSignals) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: whether it is in a wait, and whether it is free.

    A wait: the reference constant after its first move; free: in a wait with the effort
    inside the limit. Raises IdentifyError if the reference never moves.
    """
    t, ref = np.asarray(signals.t_s, float), np.asarray(signals.shaped_pos, float)
    if t.size < 3:
        raise IdentifyError(f"the run holds {t.size} samples: nothing to identify")
    scale = max(float(np.ptp(ref)), 1e-300)
    moving = np.abs(np.diff(ref)) > 1e-9 * scale
    if not moving.any() or np.ptp(ref) == 0.0:
        raise IdentifyError(
            "the reference never moves: nothing excited the machine (run a move, e.g. "
            "the commissioning scenario)"
        )
    still = np.concatenate(([False], ~moving))
    still[: int(np.argmax(moving)) + 1] = False
    inside = np.abs(np.asarray(signals.effort, float)) < signals.umax_n * (1.0 - 1e-9)
    return still, still & inside


def quiet_segments(
    signals: IdentificationSignals, min_segment_s: float = MIN_SEGMENT_S
) -> list[slice]:
    """The free responses of a run: constant shaped reference, effort inside the limit.

    Only segments after the reference first moves count (the rest before it is not a
    response to anything). Raises IdentifyError if the run has none long enough.
    """
    t = np.asarray(signals.t_s, float)
    runs = _runs(_waits_and_free(signals)[1])
    dt = float(np.median(np.diff(t)))
    long_enough = [r for r in runs if (r.stop - r.start) * dt >= min_segment_s]
    if not long_enough:
        longest = max(runs, key=lambda r: r.stop - r.start, default=None)
        found = (
            "none"
            if longest is None
            else f"the longest lasts {(longest.stop - longest.start) * dt:.3f} s from "
            f"t = {t[longest.start]:.3f} s"
        )
        raise IdentifyError(
            f"the run is too short for identification: it needs a quiet segment (constant "
            f"reference, effort inside the limit) of at least {min_segment_s:g} s after a "
            f"move, and {found}"
        )
    return long_enough


def left_out(
    signals: IdentificationSignals, used: Sequence[slice], min_segment_s: float = MIN_SEGMENT_S
) -> list[str]:
    """One sentence per wait (constant reference, at least ``min_segment_s``) not used whole.

    A wait is cut where the effort reaches the actuator's limit (the loop is not free
    there); the sentence says how much of it was used, how often the effort was at the
    limit, and that the stretches between were too short. A wait of which less than
    NOTED_SHARE is left out (a sample at the limit as the next move starts) is not named.
    """
    t = np.asarray(signals.t_s, float)
    dt = float(np.median(np.diff(t)))
    still, free = _waits_and_free(signals)
    notes = []
    for order, wait in enumerate(_runs(still), start=1):
        length = wait.stop - wait.start
        kept = sum(s.stop - s.start for s in used if wait.start <= s.start < wait.stop)
        if length * dt < min_segment_s or kept >= (1.0 - NOTED_SHARE) * length:
            continue
        limited = np.flatnonzero(~free[wait]) + wait.start
        bursts = len(_runs(~free[wait]))
        where = f"wait {order} (t = {t[wait.start]:.3f}-{t[wait.stop - 1]:.3f} s)"
        why = (
            f"the effort is at the limit ({signals.umax_n:g} N) {100 * limited.size / length:.1f} "
            f"% of its samples, in {bursts} burst{'s' if bursts != 1 else ''} (the last at t = "
            f"{t[limited[-1]]:.3f} s): no free response there, and the stretches between are "
            f"shorter than {min_segment_s:g} s"
        )
        share = f"{kept * dt:.2f} s of its {length * dt:.2f} s used"
        notes.append(f"{where} left out: {why}" if kept == 0 else f"{where}: {share}; {why}")
    return notes


def _decimation(dt_s: float, max_wn_rad_s: float) -> tuple[int, np.ndarray]:
    """Decimation factor and FIR low-pass taps for the band up to ``max_wn_rad_s``."""
    f_top = max_wn_rad_s / (2 * math.pi)
    factor = max(1, int(1.0 / (OVERSAMPLING * f_top * dt_s)))
    if factor == 1:
        return 1, np.ones(1)
    nyquist = 0.5 / dt_s
    taps = scipy.signal.firwin(8 * factor + 1, min(0.9, 1.6 * f_top / nyquist))
    return factor, taps


def _decimate(values: np.ndarray, factor: int, taps: np.ndarray) -> np.ndarray:
    """FIR-filtered (valid part only: the poles stay exactly) and decimated."""
    if factor == 1:
        return values.astype(float)
    return np.convolve(values, taps, mode="valid")[::factor]


def _pencil_poles(series: Sequence[np.ndarray], order_cap: int) -> np.ndarray:
    """Discrete poles shared by all ``series`` (stacked Hankel rows, matrix pencil)."""
    shortest = min(len(y) for y in series)
    pencil = max(4, min(shortest // 3, 120))
    rows = [
        np.lib.stride_tricks.sliding_window_view(y, pencil + 1)
        for y in series
        if len(y) > pencil + 1
    ]
    hankel = np.vstack(rows)
    _, singular, vh = np.linalg.svd(hankel, full_matrices=False)
    floor = np.median(singular[len(singular) // 2 :])
    keep = singular > max(singular[0] * 1e-9, 4.0 * floor)
    order = int(min(order_cap, pencil, max(2, keep.sum())))
    v = vh[:order].T
    return np.linalg.eigvals(np.linalg.pinv(v[:-1]) @ v[1:])


@dataclass
class _Model:
    """Continuous poles of a fit: oscillatory pairs (sigma, omega) and real decays."""

    pairs: list[tuple[float, float]]
    reals: list[float]

    def vector(self) -> np.ndarray:
        """The fit's parameters: log decay and frequency of each pair, log of each decay.

        Decays are fitted as logarithms, so that a free response's decay stays positive.
        """
        pairs = [v for sigma, omega in self.pairs for v in (math.log(sigma), omega)]
        return np.array(pairs + [math.log(r) for r in self.reals], dtype=float)

    @classmethod
    def from_vector(cls, x: np.ndarray, n_pairs: int) -> _Model:
        """The model of a parameter vector (see ``vector``)."""
        x = np.array(x, dtype=float)
        logs = np.r_[np.arange(0, 2 * n_pairs, 2), np.arange(2 * n_pairs, x.size)]
        x[logs] = np.clip(x[logs], -LOG_DECAY_LIMIT, LOG_DECAY_LIMIT)  # cannot overflow
        pairs = [(math.exp(x[2 * i]), float(x[2 * i + 1])) for i in range(n_pairs)]
        return cls(pairs, [math.exp(v) for v in x[2 * n_pairs :]])

    def basis(self, t: np.ndarray) -> np.ndarray:
        """Columns: 1, each real decay, each pair's cos and sin (t from the segment start)."""
        cols = [np.ones_like(t)]
        cols += [np.exp(-r * t) for r in self.reals]
        for sigma, omega in self.pairs:
            envelope = np.exp(-sigma * t)
            cols += [envelope * np.cos(omega * t), envelope * np.sin(omega * t)]
        return np.column_stack(cols)


def _poles_to_model(z: np.ndarray, dt: float, band: tuple[float, float]) -> _Model:
    """Pencil poles as continuous decays and pairs inside the band (stable ones only)."""
    s = np.log(z.astype(complex)) / dt
    pairs, reals = [], []
    for pole in s:
        sigma, omega = -pole.real, abs(pole.imag)
        if sigma < -0.05 * max(abs(pole), 1e-9):
            continue  # growing: noise, not a free response
        if omega < 1e-6 * max(abs(pole), 1e-9):
            reals.append(max(sigma, 1e-3))
        elif pole.imag > 0 and band[0] <= abs(pole) <= band[1]:
            pairs.append((max(sigma, 1e-3 * omega), omega))
    reals = sorted(reals)[:4]
    return _Model(pairs, reals)


#: Per signal, per segment: each pair's complex amplitude and its standard error.
Amplitudes = dict[str, list[tuple[np.ndarray, np.ndarray]]]


class _Fit:
    """Variable projection over every (signal, segment) series with shared poles.

    For given poles each series' amplitudes are a linear least-squares solution; the
    poles are refined on the projected residual, with its Jacobian in Kaufman's form
    (-P (dA/dp) c, P the projector off A's columns): one pass per evaluation.
    """

    def __init__(
        self, data: dict[str, list[tuple[np.ndarray, np.ndarray]]], band: tuple[float, float]
    ) -> None:
        self.data = data  # signal -> [(t from segment start, values)]
        self.band = band
        self.weights = {name: 1.0 / _scale(series) for name, series in data.items()}

    def _solve(self, a: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Q of A's QR, the amplitudes, the residual) of one series."""
        q, r = np.linalg.qr(a)
        coef = np.linalg.lstsq(r, q.T @ y, rcond=None)[0]
        return q, coef, y - a @ coef

    def evaluate(self, x: np.ndarray, n_pairs: int) -> tuple[np.ndarray, np.ndarray]:
        """Weighted projected residual of every series, and its Jacobian in the poles."""
        model = _Model.from_vector(x, n_pairs)
        n_real = len(model.reals)
        residuals, jacobians = [], []
        for name, series in self.data.items():
            w = self.weights[name]
            for t, y in series:
                a = model.basis(t)
                q, coef, res = self._solve(a, y)
                columns = []
                for i in range(n_pairs):
                    c_cos, c_sin = coef[1 + n_real + 2 * i], coef[2 + n_real + 2 * i]
                    cos_col, sin_col = a[:, 1 + n_real + 2 * i], a[:, 2 + n_real + 2 * i]
                    sigma = model.pairs[i][0]  # d/d log sigma, then d/d omega:
                    columns.append(-sigma * t * (c_cos * cos_col + c_sin * sin_col))
                    columns.append(t * (c_sin * cos_col - c_cos * sin_col))
                for j, decay in enumerate(model.reals):
                    columns.append(-decay * t * coef[1 + j] * a[:, 1 + j])
                d = np.column_stack(columns)
                jacobians.append(-w * (d - q @ (q.T @ d)))
                residuals.append(w * res)
        return np.concatenate(residuals), np.vstack(jacobians)

    def refine(self, model: _Model, max_nfev: int = MAX_EVALUATIONS) -> tuple[_Model, np.ndarray]:
        """Least-squares poles and their covariance (in the vector's order)."""
        n_pairs = len(model.pairs)
        x0 = model.vector()
        if x0.size == 0:
            return model, np.zeros((0, 0))
        cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

        def both(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            key = x.tobytes()
            if key not in cache:
                cache.clear()
                cache[key] = self.evaluate(x, n_pairs)
            return cache[key]

        solved = scipy.optimize.least_squares(
            lambda x: both(x)[0],
            x0,
            jac=lambda x: both(x)[1],
            x_scale=np.maximum(np.abs(x0), 1.0),
            method="lm",
            max_nfev=max_nfev,
        )
        best = _Model.from_vector(solved.x, n_pairs)
        residual, jac = self.evaluate(solved.x, n_pairs)
        dof = max(1, jac.shape[0] - jac.shape[1] - self.linear_count(best))
        variance = float(residual @ residual) / dof
        cov = variance * np.linalg.pinv(jac.T @ jac)
        return best, cov

    def linear_count(self, model: _Model) -> int:
        per = 1 + len(model.reals) + 2 * len(model.pairs)
        return per * sum(len(series) for series in self.data.values())

    def noise(self, model: _Model) -> dict[str, float]:
        """Residual RMS of each signal (its noise floor at the decimated rate)."""
        out = {}
        per = 1 + len(model.reals) + 2 * len(model.pairs)
        for name, series in self.data.items():
            joined = np.concatenate([self._solve(model.basis(t), y)[2] for t, y in series])
            dof = max(1, joined.size - len(series) * per)
            out[name] = float(np.sqrt(joined @ joined / dof))
        return out

    def amplitudes(self, model: _Model, noise: Mapping[str, float]) -> Amplitudes:
        """Per signal and segment: each pair's complex amplitude and its standard error."""
        out: Amplitudes = {}
        first = 1 + len(model.reals)
        for name, series in self.data.items():
            rows = []
            for t, y in series:
                a = model.basis(t)
                _, coef, _ = self._solve(a, y)
                var = noise[name] ** 2 * np.diag(np.linalg.pinv(a.T @ a))
                c = coef[first::2] - 1j * coef[first + 1 :: 2]
                se = np.sqrt(np.maximum(0.5 * (var[first::2] + var[first + 1 :: 2]), 0.0))
                rows.append((c, se))
            out[name] = rows
        return out

    def curves(self, model: _Model) -> dict[str, list[np.ndarray]]:
        """The fitted model of each series (for the figure)."""
        return {
            name: [y - self._solve(model.basis(t), y)[2] for t, y in series]
            for name, series in self.data.items()
        }


def _scale(series: Sequence[tuple[np.ndarray, np.ndarray]]) -> float:
    """A signal's spread in its segments (each less its mean); 1 if it is flat."""
    spread = math.sqrt(
        sum(float(np.var(y)) * y.size for _, y in series) / sum(y.size for _, y in series)
    )
    return spread if spread > 0.0 else 1.0


def _wn_zeta(sigma: float, omega: float, cov: np.ndarray) -> tuple[float, float, float, float]:
    """wn, zeta and their standard errors from (sigma, omega) and its 2x2 covariance."""
    wn = math.hypot(sigma, omega)
    zeta = sigma / wn
    grad_wn = np.array([sigma / wn, omega / wn])
    grad_zeta = np.array([omega * omega / wn**3, -sigma * omega / wn**3])
    wn_std = math.sqrt(max(0.0, float(grad_wn @ cov @ grad_wn)))
    zeta_std = math.sqrt(max(0.0, float(grad_zeta @ cov @ grad_zeta)))
    return wn, zeta, wn_std, zeta_std


def _names(signals: IdentificationSignals, use: Sequence[str] | None) -> list[str]:
    """The signals to fit: ``use``, or every one present; IdentifyError names one missing."""
    available = signals.channels()
    names = list(available) if use is None else list(use)
    unknown = [n for n in names if n not in available]
    if unknown or not names:
        raise IdentifyError(
            f"signal(s) {', '.join(unknown) or '(none)'} not in the run: it holds "
            + ", ".join(available)
        )
    return names


def identify(
    signals: IdentificationSignals,
    *,
    use: Sequence[str] | None = None,
    max_wn_rad_s: float = DEFAULT_MAX_WN_RAD_S,
    min_segment_s: float = MIN_SEGMENT_S,
) -> Identification:
    """The lightly damped modes of a run (see the module docstring for the method).

    ``use``: the signals to fit (default: every one present). The band searched starts at
    two periods of the longest quiet segment (a mode needs them there to be told from a
    trend). Raises IdentifyError if the run has no quiet segment long enough, or no signal
    moves in them.
    """
    require_positive("max_wn_rad_s", max_wn_rad_s, "identification")
    names = _names(signals, use)
    t = np.asarray(signals.t_s, dtype=float)
    segments = quiet_segments(signals, min_segment_s)
    dt = float(np.median(np.diff(t)))
    factor, taps = _decimation(dt, max_wn_rad_s)
    dt_d = dt * factor
    longest = max(s.stop - s.start for s in segments) * dt
    band = (min(4.0 * math.pi / longest, max_wn_rad_s / 2), max_wn_rad_s)
    data, flat = _series(signals.channels(), names, segments, (factor, taps, dt_d))
    fit = _Fit(data, band)
    moving = [
        y * fit.weights[name] - np.mean(y * fit.weights[name])
        for name, series in data.items()
        if not flat[name]
        for _, y in series
    ]
    model = _poles_to_model(_pencil_poles(moving, MAX_ORDER), dt_d, band)
    dropped: list[tuple[float, float, str]] = []
    model, cov, amplitudes = _prune(fit, model, dropped)
    found = _modes(model, cov, amplitudes, signals.mass, _segment_spread(fit, model))
    modes, harmonics = _harmonics(found[0])
    curves = fit.curves(model)
    offsets = [float(t[s.start]) for s in segments]
    return Identification(
        modes=sorted(modes, key=lambda m: m.wn_rad_s),
        rejected=sorted(found[1]),
        segments_s=[(float(t[s.start]), float(t[s.stop - 1])) for s in segments],
        channels=_channel_reports(data, fit.noise(model), flat),
        band_rad_s=band,
        sample_s=dt_d,
        fit={
            name: [
                (tt + off, y, c)
                for (tt, y), c, off in zip(data[name], curves[name], offsets, strict=True)
            ]
            for name in names
        },
        harmonics=harmonics,
        dropped=sorted(dropped),
        notes=[*signals.notes, *left_out(signals, segments, min_segment_s)],
    )


def _series(
    available: Mapping[str, np.ndarray],
    names: Sequence[str],
    segments: Sequence[slice],
    decimation: tuple[int, np.ndarray, float],
) -> tuple[dict[str, list[tuple[np.ndarray, np.ndarray]]], dict[str, bool]]:
    """The quiet segments of the signals ``names``, decimated, and whether each is flat there.

    ``decimation``: the factor, the filter's taps and the decimated period (s). A segment
    is (t from its start, values). Raises IdentifyError if every signal is flat.
    """
    factor, taps, dt_d = decimation
    data: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    flat: dict[str, bool] = {}
    for name in names:
        values = np.asarray(available[name], dtype=float)
        series = []
        for seg in segments:
            y = _decimate(values[seg], factor, taps)
            series.append((np.arange(y.size) * dt_d, y))
        data[name] = series
        flat[name] = all(np.ptp(values[seg]) == 0.0 for seg in segments)
    if all(flat.values()):
        raise IdentifyError(
            "the run is too quiet for identification: "
            + ", ".join(names)
            + " never change in its quiet segments (nothing rings, or the sensor's "
            "resolution hides it)"
        )
    return data, flat


def _channel_reports(
    data: Mapping[str, list[tuple[np.ndarray, np.ndarray]]],
    noise: Mapping[str, float],
    flat: Mapping[str, bool],
) -> dict[str, ChannelReport]:
    """Each signal's noise floor and the amplitude a steady mode needs to be detected in it."""
    first = next(iter(data.values()))
    n_seg = len(first)
    samples = sum(y.size for _, y in first) / n_seg
    return {
        name: ChannelReport(
            noise_rms=noise[name],
            detection_limit=DETECTABILITY_THRESHOLD
            * noise[name]
            * math.sqrt(2.0 / (samples * n_seg)),
            flat=flat[name],
        )
        for name in data
    }


def _dropped(
    pair: tuple[float, float],
    detections: Mapping[str, Detection],
    omega_std: float,
    band: tuple[float, float],
) -> str | None:
    """Why a decaying, lightly damped pair in the band that stood out a little was dropped.

    None for the others: noise, trends, sustained oscillations (zeta below MIN_ZETA) and
    pairs outside the band are no modes the run could have shown.
    """
    sigma, omega = pair
    wn = math.hypot(sigma, omega)
    best = max(detections, key=lambda name: detections[name].detectability)
    score = detections[best].detectability
    lightly_damped = MIN_ZETA <= sigma / wn <= MAX_ZETA and band[0] <= wn <= band[1]
    if not lightly_damped or score < DETECTABILITY_THRESHOLD / 3:
        return None
    if score >= DETECTABILITY_THRESHOLD:
        return (
            f"zeta {sigma / wn:.3f}, its frequency known to +-{omega_std:.3g} rad/s only, "
            f"more than {100 * MAX_RELATIVE_STD:g} %"
        )
    return (
        f"zeta {sigma / wn:.3f}, detectability {score:.1f} < {DETECTABILITY_THRESHOLD:g} in "
        f"every signal (best in {best}): too weak to count as a mode, and not ruled out"
    )


def _prune(
    fit: _Fit, model: _Model, dropped: list[tuple[float, float, str]]
) -> tuple[_Model, np.ndarray, Amplitudes]:
    """Refine; drop the least detectable pair while one is detected in no signal; repeat.

    The signals are weighted by their noise floor (estimated from a first fit) so that
    each counts by what it really shows. Each lightly damped pair dropped that stood out
    at least a third of the threshold goes to ``dropped``, with why.
    """
    model, _ = fit.refine(model)
    noise = fit.noise(model)
    fit.weights = {name: 1.0 / max(noise[name], 1e-300) for name in noise}
    while True:
        model, cov = fit.refine(model)
        noise = fit.noise(model)
        amplitudes = fit.amplitudes(model, noise)
        detections = _detections(amplitudes, len(model.pairs))
        scores = [
            max(d.detectability for d in det.values())
            if math.sqrt(max(cov[2 * i + 1, 2 * i + 1], 0.0)) <= MAX_RELATIVE_STD * omega
            else 0.0
            for i, (det, (_, omega)) in enumerate(zip(detections, model.pairs, strict=True))
        ]  # a frequency known worse than MAX_RELATIVE_STD is no mode either
        weak = [i for i, s in enumerate(scores) if s < DETECTABILITY_THRESHOLD]
        if not weak:
            return model, cov, amplitudes
        hopeless = {i for i in weak if scores[i] < DETECTABILITY_THRESHOLD / 3}
        drop = hopeless or {min(weak, key=lambda i: scores[i])}
        for i in sorted(drop):
            omega_std = math.sqrt(max(cov[2 * i + 1, 2 * i + 1], 0.0))
            if (why := _dropped(model.pairs[i], detections[i], omega_std, fit.band)) is not None:
                score = max(d.detectability for d in detections[i].values())
                dropped.append((math.hypot(*model.pairs[i]), score, why))
        model = _Model([p for i, p in enumerate(model.pairs) if i not in drop], model.reals)


def _detections(amplitudes: Amplitudes, n_pairs: int) -> list[dict[str, Detection]]:
    """Per pair and signal: amplitude (RMS over segments) and its pooled standard error."""
    out: list[dict[str, Detection]] = [{} for _ in range(n_pairs)]
    for name, rows in amplitudes.items():
        for i in range(n_pairs):
            amp = np.array([abs(c[i]) for c, _ in rows])
            se = np.array([s[i] for _, s in rows])
            z = math.sqrt(float(np.sum((amp / np.maximum(se, 1e-300)) ** 2)))
            rms = float(np.sqrt(np.mean(amp**2)))
            out[i][name] = Detection(rms, rms / z if z > 0 else math.inf)
    return out


def _unexplained(amplitudes: Amplitudes, index: int, pole: complex, mass: MassModel) -> float:
    """|H| / |U| of pair ``index``: the share of its effort the measured mass's model misses.

    H = (m1 s^2 + b1 s + k1) X - U at the pole s, pooled over the segments (both signals
    went through the same filter, so their ratio is the plant's).
    """
    impedance = mass.impedance(pole)
    efforts = np.array([c[index] for c, _ in amplitudes["effort"]])
    positions = np.array([c[index] for c, _ in amplitudes["x1"]])
    hidden = impedance * positions - efforts
    scale = max(float(np.linalg.norm(efforts)), float(np.linalg.norm(impedance * positions)))
    return float(np.linalg.norm(hidden)) / scale if scale > 0.0 else 0.0


def _segment_spread(fit: _Fit, model: _Model) -> list[tuple[float, float]]:
    """Per pair: the standard error of (wn, zeta) from fitting each segment on its own.

    The statistical errors assume white noise and a free response; noise that keeps
    driving the loop breaks both, and the spread between segments shows it.
    """
    count = len(next(iter(fit.data.values())))
    if count < 2 or not model.pairs:
        return [(0.0, 0.0)] * len(model.pairs)
    values = []
    for k in range(count):
        alone = _Fit({name: [series[k]] for name, series in fit.data.items()}, fit.band)
        alone.weights = fit.weights
        refined, _ = alone.refine(model, max_nfev=50)
        values.append([(math.hypot(sg, om), sg / math.hypot(sg, om)) for sg, om in refined.pairs])
    table = np.array(values)  # (segment, pair, [wn, zeta])
    return [tuple(v) for v in np.std(table, axis=0, ddof=1) / math.sqrt(count)]


def _harmonic_of(mode: IdentifiedMode, base: IdentifiedMode) -> int | None:
    """The multiple k (2 to MAX_HARMONIC) of ``base``'s frequency ``mode`` is at, or None.

    Within the frequency uncertainty: HARMONIC_TOLERANCE of k wn, or HARMONIC_SIGMAS
    standard errors of the difference, whichever is wider, but never more than
    MAX_RELATIVE_STD of k wn (a frequency known that badly is no harmonic of anything).
    """
    for k in range(2, MAX_HARMONIC + 1):
        sigma = HARMONIC_SIGMAS * math.hypot(mode.wn_std, k * base.wn_std)
        near = k * base.wn_rad_s
        tolerance = min(max(HARMONIC_TOLERANCE * near, sigma), MAX_RELATIVE_STD * near)
        if abs(mode.wn_rad_s - k * base.wn_rad_s) <= tolerance:
            return k
    return None


def _harmonics(modes: list[IdentifiedMode]) -> tuple[list[IdentifiedMode], list[Harmonic]]:
    """The modes without the harmonics of others, and those harmonics.

    A mode is a harmonic of a lower one it is a multiple of when it is the weaker of the
    two, or when it is a loop mode of a structural one (the loop has no pole there: the
    law's switching terms distort the structural ringing).
    """

    def strength(mode: IdentifiedMode) -> float:
        return max(d.detectability for d in mode.detections.values())

    kept: list[IdentifiedMode] = []
    harmonics: list[Harmonic] = []
    for mode in sorted(modes, key=lambda m: m.wn_rad_s):
        bases = [
            (base, k)
            for base in kept
            if (k := _harmonic_of(mode, base)) is not None
            and (
                strength(mode) < strength(base) or (mode.kind, base.kind) == ("loop", "structural")
            )
        ]
        if not bases:
            kept.append(mode)
            continue
        base, k = max(bases, key=lambda bk: strength(bk[0]))
        harmonics.append(Harmonic(mode.wn_rad_s, mode.zeta, mode.wn_std, k, base))
    return kept, harmonics


def _no_mode(wn: float, zeta: float, wn_std: float, effort: Detection | None) -> str | None:
    """Why a lightly damped pair is no mode of the loop, or None if it is one."""
    if effort is not None and not effort.detected:
        return (
            f"not in the effort (detectability {effort.detectability:.1f} < "
            f"{DETECTABILITY_THRESHOLD:g}), which acts on x1: no mode of the loop"
        )
    if wn_std > MAX_RELATIVE_STD * wn:
        return (
            f"its segments disagree: wn known to +-{wn_std:.3g} rad/s only, more "
            f"than {100 * MAX_RELATIVE_STD:g} %"
        )
    if zeta < MIN_ZETA:
        return (
            f"it does not decay (zeta {zeta:.1e} < {MIN_ZETA:g}): a sustained "
            "oscillation (a limit cycle, a disturbance), no free response"
        )
    return None


def _modes(
    model: _Model,
    cov: np.ndarray,
    amplitudes: Amplitudes,
    mass: MassModel,
    spread: Sequence[tuple[float, float]],
) -> tuple[list[IdentifiedMode], list[tuple[float, str]]]:
    """The fitted pairs as modes (lightly damped ones), each classified if it can be.

    Also the pairs that are no modes: sustained oscillations (a limit cycle, say of a
    quantised loop, or a disturbance: no free response), and, when the effort is fitted,
    pairs it does not show: the controller acts on x1, so whatever moves the loop is in
    its effort, and a pair seen in x1 alone is a sensor's or a nonlinearity's artefact.
    """
    detections = _detections(amplitudes, len(model.pairs))
    classify = "effort" in amplitudes and "x1" in amplitudes
    modes, rejected = [], []
    for i, (sigma, omega) in enumerate(model.pairs):
        to_sigma = np.diag([sigma, 1.0])  # the fit's parameter is log sigma
        block = to_sigma @ cov[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] @ to_sigma
        wn, zeta, wn_std, zeta_std = _wn_zeta(sigma, omega, block)
        wn_std, zeta_std = max(wn_std, spread[i][0]), max(zeta_std, spread[i][1])
        if zeta > MAX_ZETA:
            continue
        reason = _no_mode(wn, zeta, wn_std, detections[i].get("effort"))
        if reason is not None:
            rejected.append((wn, reason))
            continue
        share = _unexplained(amplitudes, i, complex(-sigma, omega), mass) if classify else None
        if share is None:
            kind = "unclassified"
        else:
            kind = "structural" if share >= UNEXPLAINED_THRESHOLD else "loop"
        modes.append(
            IdentifiedMode(
                wn_rad_s=wn,
                zeta=zeta,
                wn_std=wn_std,
                zeta_std=zeta_std,
                kind=kind,
                unexplained=share,
                detections=detections[i],
            )
        )
    return modes, rejected
