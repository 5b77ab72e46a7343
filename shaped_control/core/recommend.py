"""Shaper selection for an uncertainty band: the shortest shaper that keeps V under a tolerance.

Given a band of natural frequency and damping (``Band``) and a vibration tolerance, every
shaper type of the registry is designed over a small design space of its own
(``design_space``), each design's worst residual vibration over the band is measured, and
the shortest design whose worst V is within the tolerance wins (``recommend_shaper``).

What each type searches:

- zv, zvd, zvdd, mzv: the design wn at DESIGN_POINTS points across the band, the design
  zeta at the band's low, middle and high damping;
- zvdn: the same, for orders 3 to 20 (0, 1 and 2 are zv, zvd and zvdd);
- ei, ei2, ei3: the same, each with the design tolerance at EI_TOLERANCE_FACTORS times
  the tolerance (within the row's range);
- si: one design for the band itself (wn and zeta at its middle, si_width and
  si_zeta_spread its extent), with the design tolerance at SI_TOLERANCE_FACTORS times the
  tolerance; skipped when the band is wider than an SI design takes;
- none: the identity (V = 1).

Worst V over the band: the maximum of V over FREQUENCY_POINTS_MIN to FREQUENCY_POINTS_MAX
frequencies (a phase step of _PHASE_STEP rad apart over the shaper's duration, where the
bound allows) and ZETA_POINTS dampings across the band, the largest point of each damping
refined on a finer grid around it. A design is first screened on _SCREEN_POINTS
frequencies: V above the tolerance there rules it out without the full measure (the worst
V reported for a type that misses is measured in full).

With ``dt_s`` the shaper is judged as the node runs it: realised at that control period by
``discrete.discretize`` (V of the discrete impulse train); a design that cannot be realised
there (too coarse a period, too many samples) is left out.

Plain numpy/scipy: no ROS import.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from shaped_control.core.discrete import discretize
from shaped_control.core.errors import ConfigError, require_finite, require_positive, require_range
from shaped_control.core.scenario import MAX_SHAPER_SAMPLES, require_shaper_samples
from shaped_control.core.shapers import SHAPERS, Shaper, design_shaper, residual_vibration

#: Design frequencies per type, evenly across the band (ends included).
DESIGN_POINTS = 21
#: Design tolerances of the EI family, as fractions of the tolerance asked for.
EI_TOLERANCE_FACTORS = (1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1)
#: Design tolerances of SI, as fractions of the tolerance asked for (discretisation and
#: the damping band can push V a little above a design made exactly at the tolerance).
SI_TOLERANCE_FACTORS = (1.0, 0.98, 0.95, 0.9, 0.8)
#: Orders of zvdn searched (below 3 they are zv, zvd, zvdd).
ZVDN_ORDERS = range(3, 21)
#: Least and most frequencies, and the dampings, at which V is measured over a band.
FREQUENCY_POINTS_MIN = 401
FREQUENCY_POINTS_MAX = 20001
#: Frequencies of the first screen of a design: V above the tolerance there rules it out.
_SCREEN_POINTS = 101
ZETA_POINTS = 5
#: Phase step (rad) between measured frequencies: frequency step * shaper duration.
_PHASE_STEP = 0.01
#: Points of the refinement around the largest V of each damping.
_REFINE_POINTS = 41
#: V within this of the tolerance still meets it (a hump that touches it exactly).
MEET_SLACK = 1e-9


@dataclass(frozen=True)
class Band:
    """An uncertainty band of one mode: natural frequency (rad/s) and damping ratio ranges."""

    wn_low_rad_s: float
    wn_high_rad_s: float
    zeta_low: float
    zeta_high: float

    def __post_init__(self) -> None:
        """Validate: 0 < wn_low <= wn_high, 0 <= zeta_low <= zeta_high < 1."""
        low = require_positive("wn_low_rad_s", self.wn_low_rad_s, "a band")
        high = require_positive("wn_high_rad_s", self.wn_high_rad_s, "a band")
        if high < low:
            raise ConfigError(
                f"wn_high_rad_s={high!r} is below wn_low_rad_s={low!r} for a band: "
                "expected wn_low_rad_s <= wn_high_rad_s"
            )
        zeta_low = require_range(
            "zeta_low", self.zeta_low, 0.0, 1.0, context="a band", high_open=True
        )
        zeta_high = require_range(
            "zeta_high", self.zeta_high, 0.0, 1.0, context="a band", high_open=True
        )
        if zeta_high < zeta_low:
            raise ConfigError(
                f"zeta_high={zeta_high!r} is below zeta_low={zeta_low!r} for a band: "
                "expected zeta_low <= zeta_high"
            )
        for name, value in (("wn_low_rad_s", low), ("wn_high_rad_s", high)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "zeta_low", zeta_low)
        object.__setattr__(self, "zeta_high", zeta_high)

    @classmethod
    def around(
        cls,
        wn_rad_s: float,
        zeta: float,
        wn_fraction: float,
        zeta_range: tuple[float, float] | None = None,
    ) -> Band:
        """The band wn (1 +- wn_fraction), damping ``zeta_range`` (default: zeta alone)."""
        wn = require_positive("wn_rad_s", wn_rad_s, "a band")
        fraction = require_range(
            "wn_fraction", wn_fraction, 0.0, 1.0, context="a band", high_open=True
        )
        require_finite("zeta", zeta, "a band")
        zeta_low, zeta_high = (zeta, zeta) if zeta_range is None else zeta_range
        return cls(wn * (1.0 - fraction), wn * (1.0 + fraction), zeta_low, zeta_high)

    @property
    def wn_rad_s(self) -> float:
        """The design point's natural frequency: the middle of the band (rad/s)."""
        return 0.5 * (self.wn_low_rad_s + self.wn_high_rad_s)

    @property
    def zeta(self) -> float:
        """The design point's damping: the middle of the damping range."""
        return 0.5 * (self.zeta_low + self.zeta_high)

    @property
    def width(self) -> float:
        """The band's width relative to its middle frequency ((high - low) / middle)."""
        return (self.wn_high_rad_s - self.wn_low_rad_s) / self.wn_rad_s

    def design_frequencies(self) -> np.ndarray:
        """DESIGN_POINTS frequencies across the band (one if it is a single frequency)."""
        count = DESIGN_POINTS if self.wn_high_rad_s > self.wn_low_rad_s else 1
        return np.linspace(self.wn_low_rad_s, self.wn_high_rad_s, count)

    def design_zetas(self) -> list[float]:
        """The band's low, middle and high damping (one if the range is a single value)."""
        return sorted({self.zeta_low, self.zeta, self.zeta_high})

    def measured_zetas(self) -> np.ndarray:
        """The dampings at which V is measured over the band."""
        count = ZETA_POINTS if self.zeta_high > self.zeta_low else 1
        return np.linspace(self.zeta_low, self.zeta_high, count)

    def to_dict(self) -> dict[str, float]:
        """The band as plain numbers (JSON)."""
        return {
            "wn_low_rad_s": self.wn_low_rad_s,
            "wn_high_rad_s": self.wn_high_rad_s,
            "zeta_low": self.zeta_low,
            "zeta_high": self.zeta_high,
        }


@dataclass(frozen=True)
class Design:
    """One point of a type's design space: the shaper node's parameters that build it."""

    type: str
    params: dict[str, Any]

    def build(self) -> Shaper:
        """Design the shaper (``design_shaper`` with these parameters)."""
        inputs = {key: value for key, value in self.params.items() if key != "type"}
        wn, zeta = inputs.pop("wn_rad_s"), inputs.pop("zeta")
        return design_shaper(self.type, wn, zeta, **inputs)


@dataclass(frozen=True)
class Candidate:
    """The best design of one type: the shortest that meets the tolerance, else the least V."""

    type: str
    params: dict[str, Any]
    duration_s: float
    worst_vibration: float
    meets: bool
    designs_searched: int
    note: str = ""
    unrealisable: bool = False  # it has designs, none of which can be realised at dt_s

    def to_dict(self) -> dict[str, Any]:
        """The candidate as plain data (JSON)."""
        return {
            "type": self.type,
            "params": dict(self.params),
            "duration_s": self.duration_s,
            "worst_vibration": self.worst_vibration,
            "meets": self.meets,
            "designs_searched": self.designs_searched,
            "note": self.note,
            "unrealisable": self.unrealisable,
        }


@dataclass(frozen=True)
class Recommendation:
    """The shortest shaper that keeps V <= tolerance over the band, and what it beat."""

    shaper: Shaper
    type: str
    params: dict[str, object]
    worst_vibration: float
    candidates: list[Candidate]
    band: Band
    tolerance: float
    duration_s: float
    dt_s: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The recommendation as plain data (JSON)."""
        return {
            "type": self.type,
            "params": dict(self.params),
            "duration_s": self.duration_s,
            "worst_vibration": self.worst_vibration,
            "tolerance": self.tolerance,
            "band": self.band.to_dict(),
            "judged": "continuous" if self.dt_s is None else f"discrete at dt_s={self.dt_s:g}",
            "dt_s": self.dt_s,
            "amplitudes": list(self.shaper.amplitudes),
            "times_s": list(self.shaper.times_s),
            "candidates": [candidate.to_dict() for candidate in self.candidates],
        }


def _base(name: str, wn: float, zeta: float) -> dict[str, Any]:
    return {"type": name, "wn_rad_s": float(wn), "zeta": float(zeta)}


def _grid_designs(band: Band, name: str, extra: list[dict[str, Any]]) -> list[Design]:
    """Designs of ``name`` at every design frequency and damping, times each ``extra``."""
    spec = SHAPERS[name]
    return [
        Design(name, {**_base(name, wn, zeta), **more})
        for wn in band.design_frequencies()
        for zeta in band.design_zetas()
        if spec.zeta_range.low <= zeta <= spec.zeta_range.high
        for more in extra
    ]


def _ei_tolerances(name: str, tolerance: float) -> list[dict[str, Any]]:
    allowed = SHAPERS[name].tolerance_range
    levels = [tolerance * factor for factor in EI_TOLERANCE_FACTORS]
    return [{"tolerance": level} for level in levels if allowed.low <= level <= allowed.high]


def si_designs(band: Band, tolerance: float) -> list[Design]:
    """The SI designs searched for ``band`` (none if the band is wider than SI takes)."""
    spec = SHAPERS["si"]
    # to 12 decimals: the written params file says 0.4 where the band's arithmetic made
    # 0.3999999999999999, and 0 for a spread of 1.5e-16 (a design at these is the same)
    width = round(band.width, 12)
    spread = round(0.5 * (band.zeta_high - band.zeta_low), 12)
    fits = (
        width <= spec.width_range.high
        and spread <= spec.spread_range.high
        and band.zeta <= spec.zeta_range.high
    )
    if not fits:
        return []
    levels = [tolerance * f for f in SI_TOLERANCE_FACTORS]
    return [
        Design(
            "si",
            {
                **_base("si", band.wn_rad_s, band.zeta),
                "tolerance": level,
                "si_width": width,
                "si_zeta_spread": spread,
            },
        )
        for level in levels
        if spec.tolerance_range.low <= level <= spec.tolerance_range.high
    ]


def design_space(band: Band, tolerance: float) -> dict[str, list[Design]]:
    """Every design searched, by type, in the registry's order (see the module docstring)."""
    space: dict[str, list[Design]] = {}
    for name, spec in SHAPERS.items():
        if name == "none":
            space[name] = [Design(name, _base(name, band.wn_rad_s, band.zeta))]
        elif name == "si":
            space[name] = si_designs(band, tolerance)
        elif name == "zvdn":
            orders = [{"order": order} for order in ZVDN_ORDERS]
            space[name] = _grid_designs(band, name, orders)
        elif spec.uses_tolerance:
            space[name] = _grid_designs(band, name, _ei_tolerances(name, tolerance))
        else:
            space[name] = _grid_designs(band, name, [{}])
    return space


def _realised(shaper: Shaper, dt_s: float | None) -> tuple[np.ndarray, np.ndarray]:
    """(amplitudes, times_s) as judged: the shaper itself, or its realisation at dt_s."""
    if dt_s is None:
        return np.asarray(shaper.amplitudes), np.asarray(shaper.times_s)
    require_shaper_samples(shaper, dt_s)
    discrete = discretize(shaper, dt_s)
    return discrete.amplitudes, discrete.times_s


def band_curve(
    shaper: Shaper, band: Band, frequencies: np.ndarray, dt_s: float | None = None
) -> np.ndarray:
    """The worst V over the band's dampings at each of ``frequencies`` (rad/s)."""
    amplitudes, times = _realised(shaper, dt_s)
    return np.max(
        [residual_vibration(amplitudes, times, frequencies, z) for z in band.measured_zetas()],
        axis=0,
    )


def _worst_on_grid(
    amplitudes: np.ndarray, times: np.ndarray, band: Band, count: int, refine: bool
) -> float:
    """The largest V over ``count`` frequencies and the band's dampings (refined on request)."""
    low, high = band.wn_low_rad_s, band.wn_high_rad_s
    frequencies = np.linspace(low, high, count)
    step = (high - low) / max(count - 1, 1)
    worst = 0.0
    for zeta in band.measured_zetas():
        levels = residual_vibration(amplitudes, times, frequencies, zeta)
        worst = max(worst, float(levels.max()))
        if refine:
            top = frequencies[int(np.argmax(levels))]
            around = np.linspace(max(low, top - step), min(high, top + step), _REFINE_POINTS)
            worst = max(worst, float(residual_vibration(amplitudes, times, around, zeta).max()))
    return worst


def _frequency_count(band: Band, duration_s: float) -> int:
    """Frequencies measured for a shaper of ``duration_s``: a phase step apart, bounded."""
    span = (band.wn_high_rad_s - band.wn_low_rad_s) * duration_s
    return min(FREQUENCY_POINTS_MAX, max(FREQUENCY_POINTS_MIN, math.ceil(span / _PHASE_STEP) + 1))


def worst_vibration(shaper: Shaper, band: Band, dt_s: float | None = None) -> float:
    """The largest V over the whole band (see the module docstring for the grid)."""
    amplitudes, times = _realised(shaper, dt_s)
    count = _frequency_count(band, float(times[-1]))
    return _worst_on_grid(amplitudes, times, band, count, refine=True)


@dataclass(frozen=True)
class _Judged:
    design: Design
    shaper: Shaper
    duration_s: float
    worst: float
    meets: bool


def _judge(design: Design, band: Band, tolerance: float, dt_s: float | None) -> _Judged | None:
    """Build and measure one design; None if it cannot be built or realised."""
    try:
        shaper = design.build()
        _, times = _realised(shaper, dt_s)
    except ConfigError:
        return None
    duration = float(times[-1])
    screen = _worst_on_grid(*_realised(shaper, dt_s), band, _SCREEN_POINTS, refine=False)
    if screen > tolerance + MEET_SLACK:  # V on any grid is at most the worst: it misses
        return _Judged(design, shaper, duration, screen, False)
    worst = worst_vibration(shaper, band, dt_s)
    return _Judged(design, shaper, duration, worst, worst <= tolerance + MEET_SLACK)


def _ordered(designs: list[Design]) -> Iterator[Design]:
    """Designs in order of duration (SI lazily in its own order: tighter is never shorter)."""
    if designs and designs[0].type == "si":
        yield from designs
        return
    keyed = []
    for design in designs:
        try:
            keyed.append((design.build().duration_s, design))
        except ConfigError:
            continue
    yield from (design for _, design in sorted(keyed, key=lambda pair: pair[0]))


def _best_of_type(
    name: str, designs: list[Design], band: Band, tolerance: float, dt_s: float | None
) -> tuple[Candidate, _Judged | None]:
    """The type's shortest meeting design (searching in order of duration), else least V."""
    best: _Judged | None = None
    searched = 0
    for design in _ordered(designs):
        judged = _judge(design, band, tolerance, dt_s)
        if judged is None:
            continue
        searched += 1
        if judged.meets:
            best = judged
            break
        if best is None or judged.worst < best.worst:
            best = judged
    if best is not None and not best.meets:  # its screened V, measured in full
        worst = worst_vibration(best.shaper, band, dt_s)
        best = _Judged(best.design, best.shaper, best.duration_s, worst, False)
    if best is None:
        note = "not searched: the band is outside what this type can be designed for"
        unrealisable = bool(designs) and dt_s is not None
        if unrealisable:
            note = f"none of its {len(designs)} designs can be realised at dt_s={dt_s:g}"
        if name == "si" and not designs:
            note = "not searched: band wider than an SI design takes (si_width, si_zeta_spread)"
        return Candidate(name, {}, math.inf, math.inf, False, 0, note, unrealisable), None
    candidate = Candidate(
        name, dict(best.design.params), best.duration_s, best.worst, best.meets, searched
    )
    return candidate, best


def recommend_shaper(
    band: Band,
    tolerance: float,
    dt_s: float | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> Recommendation:
    """The shortest covered shaper whose worst V over ``band`` is at most ``tolerance``.

    ``tolerance`` is a fraction (0 < tolerance < 1). With ``dt_s`` (s) every design is
    judged as realised at that control period. ``progress`` is told each type as its
    search starts. Raises ConfigError if no design of the covered space meets the
    tolerance, naming the closest.
    """
    level = require_range(
        "tolerance", tolerance, 0.0, 1.0, context="a recommendation", low_open=True, high_open=True
    )
    if dt_s is not None:
        require_positive("dt_s", dt_s, "a recommendation")
    candidates: list[Candidate] = []
    winners: list[tuple[float, float, int, _Judged]] = []
    space = design_space(band, level)
    for index, (name, designs) in enumerate(space.items()):
        if progress is not None:
            progress(f"[{index + 1}/{len(space)}] {name}: {len(designs)} designs")
        candidate, judged = _best_of_type(name, designs, band, level, dt_s)
        candidates.append(candidate)
        if judged is not None and judged.meets:
            winners.append((judged.duration_s, judged.worst, index, judged))
    if not winners:
        raise _none_meets(candidates, band, level, dt_s)
    duration, worst, _, chosen = min(winners, key=lambda item: item[:3])
    return Recommendation(
        shaper=chosen.shaper,
        type=chosen.design.type,
        params=dict(chosen.design.params),
        worst_vibration=worst,
        candidates=candidates,
        band=band,
        tolerance=level,
        dt_s=dt_s,
        duration_s=duration,
    )


def _none_meets(
    candidates: list[Candidate], band: Band, level: float, dt_s: float | None
) -> ConfigError:
    """Why no design meets the tolerance: none realisable at ``dt_s``, or the closest one."""
    if dt_s is not None and not any(c.designs_searched for c in candidates if c.type != "none"):
        return ConfigError(
            f"no shaper for wn {band.wn_low_rad_s:g} to {band.wn_high_rad_s:g} rad/s can be "
            f"realised at dt_s={dt_s:g} (a period must be shorter than half the mode's, and a "
            f"shaper at most {MAX_SHAPER_SAMPLES:,} samples long): change the control period"
        )
    closest = min(candidates, key=lambda c: c.worst_vibration)
    unrealised = [c.type for c in candidates if c.unrealisable]
    left_out = f" ({', '.join(unrealised)}: not realisable at dt_s={dt_s:g})" if unrealised else ""
    return ConfigError(
        f"no covered shaper keeps V <= {level:g} over wn {band.wn_low_rad_s:g} to "
        f"{band.wn_high_rad_s:g} rad/s, zeta {band.zeta_low:g} to {band.zeta_high:g}: the "
        f"closest is {closest.type} with V = {closest.worst_vibration:.4g}; raise the "
        "tolerance or narrow the band" + left_out
    )
