"""Input shapers: impulse sequences that cancel a lightly damped mode, and their analysis.

One registry, ``SHAPERS``, maps each shaper name to a frozen ``ShaperSpec`` (builder, valid
damping and tolerance ranges, expected residual at the design point); ``design_shaper``
validates its inputs against that row and builds the ``Shaper``. Also: custom impulse
sequences, multi-mode shapers by convolution, and the residual vibration V of any
sequence (percentage vibration relative to an unshaped step, Singer and Seering 1990):

    V(wn, zeta) = exp(-zeta wn t_N) |sum_i A_i exp(zeta wn t_i) exp(j wd t_i)| / sum_i A_i

Plain numpy/scipy: no ROS import.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from shaped_control.core.ei_shapers import solve_ei
from shaped_control.core.errors import (
    ConfigError,
    require_choice,
    require_finite,
    require_positive,
    require_range,
)
from shaped_control.core.si_shapers import SI_SPREAD_RANGE, SI_WIDTH_RANGE, solve_si

#: Impulses closer in time than this (s) are merged into one.
MERGE_TIME_S = 1e-12
#: A custom sequence's amplitudes must sum to 1 within this (then they are normalised).
AMPLITUDE_SUM_TOLERANCE = 1e-6
#: Slack (absolute V) when deciding whether V <= tolerance, for humps that touch it exactly.
_BAND_SLACK = 1e-9
#: Step of the ratio grid that brackets the edges of an insensitivity band.
_BAND_STEP = 1e-3


@dataclass(frozen=True)
class Mode:
    """A lightly damped mode: natural frequency wn_rad_s > 0 (rad/s), damping 0 <= zeta < 1."""

    wn_rad_s: float
    zeta: float

    def __post_init__(self) -> None:
        """Validate and store both values as floats."""
        object.__setattr__(self, "wn_rad_s", require_positive("wn_rad_s", self.wn_rad_s, "a mode"))
        zeta = require_range("zeta", self.zeta, 0.0, 1.0, context="a mode", high_open=True)
        object.__setattr__(self, "zeta", zeta)
        if not math.isfinite(self.damped_period_s):
            raise ConfigError(
                f"wn_rad_s={self.wn_rad_s!r} with zeta={zeta!r} gives a damped period that is "
                "not a finite number: no shaper can be timed for it; raise wn_rad_s"
            )

    @property
    def wd_rad_s(self) -> float:
        """Damped natural frequency wn sqrt(1 - zeta^2) (rad/s)."""
        return self.wn_rad_s * math.sqrt(1.0 - self.zeta**2)

    @property
    def damped_period_s(self) -> float:
        """Damped period 2 pi / wd (s)."""
        return 2.0 * math.pi / self.wd_rad_s


@dataclass(frozen=True)
class Shaper:
    """An impulse sequence: amplitudes sum to 1, times_s (s) ascending from 0.

    ``name`` is the registry name, ``"custom"``, or ``"zv*zvd"`` for a convolution;
    ``modes`` the design mode(s) (() for a custom shaper without a mode); ``factors`` the
    shapers a convolution was built from (() otherwise).
    """

    name: str
    amplitudes: tuple[float, ...]
    times_s: tuple[float, ...]
    modes: tuple[Mode, ...]
    factors: tuple[Shaper, ...] = ()

    def __post_init__(self) -> None:
        """Check the invariants (lengths, times from 0 ascending, unit sum)."""
        _check_sequence(np.asarray(self.amplitudes, float), np.asarray(self.times_s, float))
        _check_sum(float(math.fsum(self.amplitudes)))

    @property
    def duration_s(self) -> float:
        """Time of the last impulse (s): how much the shaper lengthens a move."""
        return self.times_s[-1]


class DesignResidual(enum.Enum):
    """What V equals at the design point: 0, the tolerance (a hump there), or 1 (unshaped)."""

    ZERO = "zero"
    TOLERANCE = "tolerance"
    UNSHAPED = "unshaped"
    BOUNDED = "bounded"  # at most the tolerance (SI: V <= Vtol over its whole band)

    def expected(self, tolerance: float) -> float:
        """Return the expected V at the design point (for BOUNDED: its upper bound)."""
        return {"zero": 0.0, "tolerance": tolerance, "unshaped": 1.0, "bounded": tolerance}[
            self.value
        ]

    def holds(self, level: float, tolerance: float, slack: float = 1e-9) -> bool:
        """Whether V = ``level`` at the design point is what this row promises."""
        bound = self.expected(tolerance)
        if self is DesignResidual.BOUNDED:
            return level <= bound + slack
        return abs(level - bound) <= slack


@dataclass(frozen=True)
class Interval:
    """A closed (or half-open) interval of valid values, checked with ``require_range``."""

    low: float
    high: float
    low_open: bool = False
    high_open: bool = False

    def check(self, name: str, value: float, context: str) -> float:
        """Return ``value`` if inside, else raise ConfigError naming ``name`` and the range."""
        return require_range(
            name,
            value,
            self.low,
            self.high,
            context=context,
            low_open=self.low_open,
            high_open=self.high_open,
        )


#: builder(mode, tolerance, order, band) -> (amplitudes, times_s); inputs already validated.
#: ``band`` is (si_width, si_zeta_spread), used by the SI row only.
Builder = Callable[[Mode, float, int, tuple[float, float]], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class ShaperSpec:
    """One registry row: how to build a shaper and where its design holds."""

    name: str
    label: str
    builder: Builder
    zeta_range: Interval
    description: str
    design_residual: DesignResidual
    tolerance_range: Interval | None = None  # None: the shaper takes no tolerance
    order_range: Interval | None = None  # None: the shaper takes no order
    width_range: Interval | None = None  # None: the shaper takes no band (si_width)
    spread_range: Interval | None = None  # None: the shaper takes no si_zeta_spread

    @property
    def uses_tolerance(self) -> bool:
        """Whether ``tolerance`` is an input of this shaper."""
        return self.tolerance_range is not None

    @property
    def uses_order(self) -> bool:
        """Whether ``order`` is an input of this shaper."""
        return self.order_range is not None

    @property
    def uses_band(self) -> bool:
        """Whether ``si_width`` and ``si_zeta_spread`` are inputs of this shaper."""
        return self.width_range is not None


def _decay(mode: Mode, fraction: float) -> float:
    """Return exp(-zeta wn t) at t = fraction of the damped period."""
    return math.exp(-mode.zeta * mode.wn_rad_s * fraction * mode.damped_period_s)


def _none(
    mode: Mode, tolerance: float, order: int, band: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Identity: one impulse of 1 at 0 s."""
    return np.ones(1), np.zeros(1)


def _zvdn(
    mode: Mode, tolerance: float, order: int, band: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """ZV-D^n: amplitudes binomial(n+1, i) K^i normalised, at times i Td/2."""
    k = _decay(mode, 0.5)
    index = np.arange(order + 2)
    weights = np.array([math.comb(order + 1, i) for i in index], float) * k**index
    kept = weights > 0.0  # K^i underflows for a high order at a damping near 1: no impulse
    return weights[kept] / weights[kept].sum(), index[kept] * mode.damped_period_s / 2.0


def _zv(
    mode: Mode, tolerance: float, order: int, band: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """ZV (eq. 1): A = [1, K] / (1 + K), t = [0, Td/2]."""
    return _zvdn(mode, tolerance, 0)


def _zvd(
    mode: Mode, tolerance: float, order: int, band: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """ZVD (eq. 2): A = [1, 2K, K^2] / (1 + K)^2, t = [0, Td/2, Td]."""
    return _zvdn(mode, tolerance, 1)


def _zvdd(
    mode: Mode, tolerance: float, order: int, band: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """ZVDD: A = [1, 3K, 3K^2, K^3] / (1 + K)^3 at i Td/2."""
    return _zvdn(mode, tolerance, 2)


def _mzv(
    mode: Mode, tolerance: float, order: int, band: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """MZV: three impulses at 0, 3/8 and 3/4 of the damped period (V = 0 exactly)."""
    k = _decay(mode, 0.375)
    first = 1.0 - 1.0 / math.sqrt(2.0)
    weights = np.array([first, (math.sqrt(2.0) - 1.0) * k, first * k * k])
    return weights / weights.sum(), np.array([0.0, 0.375, 0.75]) * mode.damped_period_s


def _ei_builder(humps: int) -> Builder:
    """Return the builder of the exact damped ``humps``-hump EI shaper."""

    def build(
        mode: Mode, tolerance: float, order: int, band: tuple[float, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        amplitudes, times = solve_ei(humps, mode.zeta, tolerance)
        return np.array(amplitudes), np.array(times) / mode.wn_rad_s

    build.__doc__ = f"Exact damped {humps}-hump EI shaper (see ei_shapers)."
    return build


def _si(
    mode: Mode, tolerance: float, order: int, band: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Specified-Insensitivity shaper for wn (1 +- si_width/2), zeta +- spread (si_shapers)."""
    amplitudes, times = solve_si(band[0], mode.zeta, band[1], tolerance)
    return np.array(amplitudes), np.array(times) / mode.wn_rad_s


_ANY_ZETA = Interval(0.0, 1.0, high_open=True)
_ROWS = (
    ShaperSpec(
        "none",
        "no shaper",
        _none,
        _ANY_ZETA,
        "identity: one impulse at 0, the reference passes unchanged",
        DesignResidual.UNSHAPED,
    ),
    ShaperSpec(
        "zv", "ZV", _zv, _ANY_ZETA, "zero vibration: 2 impulses over Td/2", DesignResidual.ZERO
    ),
    ShaperSpec(
        "zvd",
        "ZVD",
        _zvd,
        _ANY_ZETA,
        "zero vibration and derivative: 3 impulses over Td",
        DesignResidual.ZERO,
    ),
    ShaperSpec(
        "zvdd",
        "ZVDD",
        _zvdd,
        _ANY_ZETA,
        "zero vibration, two derivatives: 4 impulses over 3Td/2",
        DesignResidual.ZERO,
    ),
    ShaperSpec(
        "zvdn",
        "ZV-D^n",
        _zvdn,
        _ANY_ZETA,
        "zero vibration and n derivatives: n+2 impulses over (n+1)Td/2",
        DesignResidual.ZERO,
        order_range=Interval(0, 20),
    ),
    ShaperSpec(
        "mzv", "MZV", _mzv, _ANY_ZETA, "modified ZV: 3 impulses over 3Td/4", DesignResidual.ZERO
    ),
    ShaperSpec(
        "ei",
        "EI",
        _ei_builder(1),
        Interval(0.0, 0.3),
        "extra insensitive: hump Vtol at the design frequency, 3 impulses over Td",
        DesignResidual.TOLERANCE,
        tolerance_range=Interval(0.001, 0.2),
    ),
    ShaperSpec(
        "ei2",
        "2-hump EI",
        _ei_builder(2),
        Interval(0.0, 0.2),
        "2-hump EI: zero at the design frequency, humps Vtol, 4 impulses over 3Td/2",
        DesignResidual.ZERO,
        tolerance_range=Interval(0.001, 0.2),
    ),
    ShaperSpec(
        "ei3",
        "3-hump EI",
        _ei_builder(3),
        Interval(0.0, 0.15),
        "3-hump EI: hump Vtol at the design frequency, 5 impulses over 2Td",
        DesignResidual.TOLERANCE,
        tolerance_range=Interval(0.001, 0.15),
    ),
    ShaperSpec(
        "si",
        "SI",
        _si,
        Interval(0.0, 0.5),
        "specified insensitivity: the shortest found with V <= Vtol over wn (1 +- si_width/2) "
        "and zeta +- si_zeta_spread, designed numerically",
        DesignResidual.BOUNDED,
        tolerance_range=Interval(0.001, 0.2),
        width_range=Interval(SI_WIDTH_RANGE[0], SI_WIDTH_RANGE[1]),
        spread_range=Interval(SI_SPREAD_RANGE[0], SI_SPREAD_RANGE[1]),
    ),
)
#: The one shaper registry: name -> spec. CLI choices, node checks and tests read it.
SHAPERS: Mapping[str, ShaperSpec] = MappingProxyType({row.name: row for row in _ROWS})


def _require_order(order: object, spec: ShaperSpec) -> int:
    """Return ``order`` if it is an int inside the spec's order range, else raise."""
    if isinstance(order, bool) or not isinstance(order, int | np.integer):
        raise ConfigError(
            f"order={order!r} is not an integer for {spec.label}: expected an int "
            f"{spec.order_range.low:g} <= order <= {spec.order_range.high:g}"
        )
    spec.order_range.check("order", int(order), spec.label)
    return int(order)


def design_shaper(
    name: str,
    wn_rad_s: float,
    zeta: float,
    *,
    tolerance: float = 0.05,
    order: int | None = None,
    si_width: float = 0.4,
    si_zeta_spread: float = 0.0,
) -> Shaper:
    """Design the registry shaper ``name`` for the mode (wn_rad_s in rad/s, zeta).

    ``tolerance`` (fraction, e.g. 0.05 = 5 %) is used by the EI family and SI only,
    ``order`` (the number of derivative constraints) by "zvdn" only, where it is required;
    ``si_width`` (the band wn (1 +- si_width/2)) and ``si_zeta_spread`` (the band of
    damping zeta +- spread) by "si" only; each is ignored by the shapers that do not use
    it. Raises ConfigError naming the input and its valid range (the ranges are the
    registry row's).
    """
    require_choice("name", name, SHAPERS, "a shaper")
    spec = SHAPERS[name]
    wn = require_positive("wn_rad_s", wn_rad_s, spec.label)
    spec.zeta_range.check("zeta", zeta, spec.label)
    mode = Mode(wn, float(zeta))
    level = 0.0
    if spec.tolerance_range is not None:
        level = spec.tolerance_range.check("tolerance", tolerance, spec.label)
    degree = _require_order(order, spec) if spec.uses_order else 0
    band = (0.0, 0.0)
    if spec.width_range is not None and spec.spread_range is not None:
        band = (
            spec.width_range.check("si_width", si_width, spec.label),
            spec.spread_range.check("si_zeta_spread", si_zeta_spread, spec.label),
        )
    amplitudes, times = spec.builder(mode, level, degree, band)
    return Shaper(name, _floats(amplitudes), _floats(times), (mode,))


def _floats(values: np.ndarray) -> tuple[float, ...]:
    """Return ``values`` as a tuple of Python floats."""
    return tuple(float(value) for value in values)


def _check_sequence(amplitudes: np.ndarray, times_s: np.ndarray) -> None:
    """Raise ConfigError unless the sequence is finite, non-empty, from 0 and ascending."""
    if amplitudes.ndim != 1 or amplitudes.shape != times_s.shape or amplitudes.size == 0:
        raise ConfigError(
            f"amplitudes (length {amplitudes.size}) and times_s (length {times_s.size}) "
            "must be non-empty 1-D sequences of the same length"
        )
    for label, values in (("amplitudes", amplitudes), ("times_s", times_s)):
        for index, value in enumerate(values.tolist()):
            require_finite(f"{label}[{index}]", value, "a shaper")
    if times_s[0] != 0.0 or np.any(np.diff(times_s) <= 0.0):
        raise ConfigError(
            f"times_s={tuple(times_s.tolist())!r} is invalid for a shaper: "
            "expected strictly ascending times starting at 0 s"
        )


def _check_sum(total: float) -> None:
    """Raise ConfigError unless ``total`` is 1 within AMPLITUDE_SUM_TOLERANCE."""
    if abs(total - 1.0) > AMPLITUDE_SUM_TOLERANCE:
        raise ConfigError(
            f"amplitudes sum to {total!r} for a shaper: expected 1 within "
            f"{AMPLITUDE_SUM_TOLERANCE:g} (unity gain)"
        )


def _merge(amplitudes: np.ndarray, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sort by time and merge impulses closer than MERGE_TIME_S (amplitudes added)."""
    order = np.argsort(times_s, kind="stable")
    times_sorted, amplitudes_sorted = times_s[order], amplitudes[order]
    starts = np.concatenate(([True], np.diff(times_sorted) > MERGE_TIME_S))
    groups = np.cumsum(starts) - 1
    merged = np.zeros(int(groups[-1]) + 1)
    np.add.at(merged, groups, amplitudes_sorted)
    return merged, times_sorted[starts]


def custom_shaper(
    amplitudes: Sequence[float] | np.ndarray,
    times_s: Sequence[float] | np.ndarray,
    *,
    mode: Mode | None = None,
) -> Shaper:
    """Build a shaper from a user's impulse sequence (times in s).

    The impulses are sorted by time for the user and those closer than MERGE_TIME_S merged;
    the times must be >= 0 with the earliest at 0 s (a shaper adds no pure delay), and the
    amplitudes must sum to 1 within AMPLITUDE_SUM_TOLERANCE (1e-6), after which they are
    normalised to sum exactly 1. ``mode`` is the design mode, if any (discretize uses it).
    """
    values = np.asarray(amplitudes, dtype=float)
    moments = np.asarray(times_s, dtype=float)
    if values.ndim != 1 or values.shape != moments.shape or values.size == 0:
        _check_sequence(values, moments)
    for index, value in enumerate(moments.tolist()):
        require_finite(f"times_s[{index}]", value, "a custom shaper")
        if value < 0.0:
            raise ConfigError(
                f"times_s[{index}]={value!r} is out of range for a custom shaper: expected >= 0"
            )
    merged, times = _merge(values, moments)
    total = float(math.fsum(merged))
    _check_sequence(merged, times)
    _check_sum(total)
    modes = () if mode is None else (mode,)
    return Shaper("custom", _floats(merged / total), _floats(times), modes)


def _primitives(shaper: Shaper) -> tuple[Shaper, ...]:
    """Return the non-convolved shapers ``shaper`` is made of."""
    return shaper.factors if shaper.factors else (shaper,)


def convolve_shapers(*shapers: Shaper) -> Shaper:
    """Convolve shapers into one multi-mode shaper (each keeps V = 0 at its own modes).

    Coincident impulses (within MERGE_TIME_S) are merged; ``factors`` holds the
    non-convolved shapers and ``modes`` their modes concatenated. One shaper is returned
    unchanged.
    """
    if not shapers:
        raise ConfigError("convolve_shapers needs at least one shaper, got none")
    if len(shapers) == 1:
        return shapers[0]
    amplitudes, times = np.ones(1), np.zeros(1)
    for shaper in shapers:
        amplitudes = np.outer(amplitudes, shaper.amplitudes).ravel()
        times = np.add.outer(times, shaper.times_s).ravel()
    merged, merged_times = _merge(amplitudes, times)
    factors = tuple(part for shaper in shapers for part in _primitives(shaper))
    modes = tuple(mode for shaper in shapers for mode in shaper.modes)
    name = "*".join(part.name for part in factors)
    return Shaper(name, _floats(merged / merged.sum()), _floats(merged_times), modes, factors)


def _require_positive_array(name: str, values: np.ndarray, context: str) -> None:
    """Raise ConfigError for the first element of ``values`` that is not finite and > 0."""
    bad = ~(np.isfinite(values) & (values > 0.0))
    if np.any(bad):
        index = int(np.flatnonzero(bad)[0])
        require_positive(
            f"{name}[{index}]" if values.ndim else name, float(values.flat[index]), context
        )


def residual_vibration(
    amplitudes: Sequence[float] | np.ndarray,
    times_s: Sequence[float] | np.ndarray,
    wn_rad_s: float | np.ndarray,
    zeta: float,
) -> np.ndarray:
    """Return the residual vibration V (fraction of an unshaped step's) at each wn_rad_s.

    V = exp(-zeta wn t_N) |sum A_i exp(zeta wn t_i) exp(j wd t_i)| / sum A_i, with
    wd = wn sqrt(1 - zeta^2); vectorised over ``wn_rad_s`` (rad/s, any shape).
    """
    values = np.asarray(amplitudes, dtype=float)
    moments = np.asarray(times_s, dtype=float)
    if values.ndim != 1 or values.shape != moments.shape or values.size == 0:
        _check_sequence(values, moments)
    damping = require_range("zeta", zeta, 0.0, 1.0, context="residual_vibration", high_open=True)
    frequencies = np.asarray(wn_rad_s, dtype=float)
    _require_positive_array("wn_rad_s", frequencies, "residual_vibration")
    pole = complex(damping, math.sqrt(1.0 - damping**2))
    shift = moments - moments.max()
    vectors = np.exp(np.multiply.outer(frequencies * pole, shift)) @ values
    return np.abs(vectors) / values.sum()


def _reference_frequency(shaper: Shaper, wn_rad_s: float | None) -> float:
    """Return the frequency (rad/s) ratios refer to: ``wn_rad_s`` or the first mode's."""
    if wn_rad_s is not None:
        return require_positive("wn_rad_s", wn_rad_s, "a sensitivity curve")
    if not shaper.modes:
        raise ConfigError(
            f"shaper {shaper.name!r} has no design mode: pass wn_rad_s to normalise frequency"
        )
    return shaper.modes[0].wn_rad_s


def sensitivity_curve(
    shaper: Shaper,
    zeta: float,
    ratios: Sequence[float] | np.ndarray,
    *,
    wn_rad_s: float | None = None,
) -> np.ndarray:
    """Return V at the normalised frequencies ``ratios`` (wn / design wn) for damping zeta.

    The design wn is the shaper's first mode, or ``wn_rad_s`` if given (needed for a
    custom shaper without a mode).
    """
    reference = _reference_frequency(shaper, wn_rad_s)
    frequencies = np.asarray(ratios, dtype=float) * reference
    return residual_vibration(shaper.amplitudes, shaper.times_s, frequencies, zeta)


@dataclass(frozen=True)
class InsensitivityBand:
    """The contiguous normalised frequency band around 1 where V <= tolerance."""

    low_ratio: float
    high_ratio: float

    @property
    def width(self) -> float:
        """Width of the band in normalised frequency (0 if V > tolerance at ratio 1)."""
        return self.high_ratio - self.low_ratio


def _band_edge(excess: Callable[[np.ndarray], np.ndarray], direction: float, limit: float) -> float:
    """Return the last ratio with V <= tolerance walking from 1 in ``direction``.

    ``excess`` is V - tolerance; on the coarse grid a point counts as inside up to
    _BAND_SLACK (for humps touching the tolerance), the edge itself is bisected exactly.
    """
    count = round(abs(limit - 1.0) / _BAND_STEP)
    grid = 1.0 + direction * _BAND_STEP * np.arange(count + 1)
    outside = np.flatnonzero(excess(grid) > _BAND_SLACK)
    if outside.size == 0:
        return float(grid[-1])
    inside, beyond = grid[outside[0] - 1], grid[outside[0]]
    for _ in range(60):
        middle = 0.5 * (inside + beyond)
        if excess(np.array([middle]))[0] > 0.0:
            beyond = middle
        else:
            inside = middle
    return float(inside)


def insensitivity_band(
    shaper: Shaper,
    tolerance: float,
    *,
    zeta: float | None = None,
    wn_rad_s: float | None = None,
    max_ratio: float = 4.0,
) -> InsensitivityBand:
    """Return the contiguous band of wn / design wn around 1 where V <= tolerance.

    ``zeta`` defaults to the first mode's damping (0 without a mode). The band is searched
    in (0, max_ratio]; an edge not found there is reported at the search limit. A hump that
    touches the tolerance exactly counts as inside (slack 1e-9). If V > tolerance at
    ratio 1 the band is empty (both ends 1, width 0).
    """
    level_limit = require_range(
        "tolerance", tolerance, 0.0, 1.0, context="a band", low_open=True, high_open=True
    )
    damping = zeta if zeta is not None else (shaper.modes[0].zeta if shaper.modes else 0.0)
    upper = require_range("max_ratio", max_ratio, 1.0, 1e3, context="a band", low_open=True)

    def excess(ratios: np.ndarray) -> np.ndarray:
        return sensitivity_curve(shaper, damping, ratios, wn_rad_s=wn_rad_s) - level_limit

    if excess(np.ones(1))[0] > _BAND_SLACK:
        return InsensitivityBand(1.0, 1.0)
    return InsensitivityBand(_band_edge(excess, -1.0, _BAND_STEP), _band_edge(excess, 1.0, upper))
