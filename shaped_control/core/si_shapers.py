"""Specified-Insensitivity (SI) shapers: the shortest impulse sequence with V <= Vtol on a band.

An SI shaper (Singhose, Seering and Singer 1996) keeps the residual vibration at most
Vtol over a whole band of natural frequencies, here also over a band of damping ratios,
and is as short as that allows. It is designed numerically, in normalised frequency
(design frequency 1 rad/s; divide the times by wn afterwards):

- Impulses may sit on a time grid of step Td / COARSE_PER_PERIOD (Td the damped period at
  the design damping). For a duration of n steps, the amplitudes (>= 0, sum 1) that
  minimise the largest V over sample points of the band are a linear programme, with the
  modulus of each vibration vector bounded by cutting planes (``scipy.optimize.linprog``,
  HiGHS: deterministic).
- The grids of n and n + 1 steps are nested, so "some amplitudes meet Vtol" is monotone in
  n: the shortest n is found by doubling, then bisection.
- Then the duration is refined on a grid REFINE times finer, with impulses allowed only
  near those of the coarse solution (stretched to the shorter duration): durations are
  tried downwards, one fine step at a time, until one misses the target. The duration
  found is within Td / (COARSE_PER_PERIOD * REFINE) of the grid's best.
- The result is checked on a dense grid of the band; points above the target join the
  samples and the search goes on from there (an exchange method), until the dense check
  holds. The design aims DESIGN_MARGIN below Vtol, so V stays below Vtol between the
  points of the dense check too.

Plain numpy/scipy: no ROS import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import linprog

from shaped_control.core.errors import ConfigError

#: Valid band width (frequency ratio 1 +- width/2) and damping spread of an SI design.
SI_WIDTH_RANGE = (0.0, 1.0)
SI_SPREAD_RANGE = (0.0, 0.2)
#: Steps of the coarse impulse time grid per damped period at the design damping.
COARSE_PER_PERIOD = 32
#: Fine grid steps per coarse step in the refinement.
REFINE = 4
#: Longest shaper searched, in damped periods.
MAX_PERIODS = 8
#: Directions of the first cuts that bound |vibration vector| in the linear programme.
POLYGON_SIDES = 4
#: Relative margin below Vtol that the design aims at.
DESIGN_MARGIN = 1e-4
#: Phase step (rad) between sample frequencies of the programme: ratio step * duration.
_SAMPLE_PHASE = 0.5
#: Phase step (rad) of the dense check.
_CHECK_PHASE = 0.01
#: Amplitudes below this (after the programme) are dropped.
_NEGLIGIBLE = 1e-10
#: Rounds of cuts of one linear programme before giving up.
_MAX_CUT_ROUNDS = 50
#: Rounds of the exchange method before giving up.
_MAX_ROUNDS = 20


@dataclass(frozen=True)
class SIBand:
    """The normalised band of an SI design: ratio 1 +- width/2, damping zeta +- spread."""

    width: float
    zeta: float
    spread: float

    @property
    def ratios(self) -> tuple[float, float]:
        """Lowest and highest frequency ratio of the band."""
        return 1.0 - self.width / 2.0, 1.0 + self.width / 2.0

    @property
    def zetas(self) -> tuple[float, float]:
        """Lowest and highest damping of the band (the lower one at least 0)."""
        return max(0.0, self.zeta - self.spread), self.zeta + self.spread


def _points(band: SIBand, duration: float, phase: float, zeta_count: int) -> np.ndarray:
    """Return (count, 2) sample points (ratio, zeta) of the band, ends included."""
    low, high = band.ratios
    count = max(3, math.ceil((high - low) * duration / phase) + 1)
    ratios = np.linspace(low, high, count)
    zeta_low, zeta_high = band.zetas
    zetas = np.linspace(zeta_low, zeta_high, zeta_count if zeta_high > zeta_low else 1)
    grid = np.array(np.meshgrid(ratios, zetas, indexing="ij")).reshape(2, -1).T
    return grid


def _vectors(points: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Return the (points, impulses) matrix of vibration terms, referred to the last time."""
    ratios, zetas = points[:, 0], points[:, 1]
    poles = ratios * (zetas + 1j * np.sqrt(1.0 - zetas**2))
    return np.exp(np.multiply.outer(poles, times - times[-1]))


def _levels(amplitudes: np.ndarray, times: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Return V at each (ratio, zeta) point."""
    return np.abs(_vectors(points, times) @ amplitudes)


def _bounded(rows: np.ndarray) -> tuple[float, np.ndarray]:
    """Return (s, amplitudes) minimising s with rows @ amplitudes <= s, amplitudes >= 0, sum 1."""
    count = rows.shape[1]
    result = linprog(
        np.eye(count + 1)[-1],
        A_ub=np.hstack((rows, -np.ones((rows.shape[0], 1)))),
        b_ub=np.zeros(rows.shape[0]),
        A_eq=np.hstack((np.ones((1, count)), np.zeros((1, 1)))),
        b_eq=[1.0],
        bounds=[(0.0, None)] * (count + 1),
        method="highs",
    )
    if result.status != 0:
        raise ConfigError(f"the SI linear programme failed: {result.message}")
    return float(result.x[-1]), np.asarray(result.x[:count])


def _meets(points: np.ndarray, times: np.ndarray, target: float) -> np.ndarray | None:
    """Return amplitudes (>= 0, sum 1) with V <= target at every point, or None if none exist.

    |W| <= s is replaced by cuts Re(W e^{-j theta}) <= s: first POLYGON_SIDES directions,
    then, while some |W| exceeds the target, the direction of each such W (a cutting-plane
    method). Every cut is implied by |W| <= s, so an optimum s above the target proves that
    no amplitudes meet it.
    """
    terms = _vectors(points, times)
    angles = 2.0 * math.pi * np.arange(POLYGON_SIDES) / POLYGON_SIDES
    rows = np.multiply.outer(np.exp(-1j * angles), terms).reshape(-1, times.size).real
    for _ in range(_MAX_CUT_ROUNDS):
        bound, amplitudes = _bounded(rows)
        if bound > target:
            return None
        vectors = terms @ amplitudes
        above = np.abs(vectors) > target
        if not np.any(above):
            return amplitudes
        turns = np.exp(-1j * np.angle(vectors[above]))
        rows = np.vstack((rows, (turns[:, None] * terms[above]).real))
    raise ConfigError(f"the SI cutting planes did not settle in {_MAX_CUT_ROUNDS} rounds")


class _Search:
    """The shortest grid duration whose best amplitudes keep V under a target at samples."""

    def __init__(self, band: SIBand, tolerance: float) -> None:
        self.band = band
        self.step = 2.0 * math.pi / math.sqrt(1.0 - band.zeta**2) / COARSE_PER_PERIOD
        self.target = tolerance * (1.0 - DESIGN_MARGIN)
        self.extra = np.zeros((0, 2))  # points added by the exchange

    def solve(self, times: np.ndarray) -> np.ndarray | None:
        """Return the best amplitudes at ``times``, or None if they miss the target."""
        points = np.vstack((_points(self.band, float(times[-1]), _SAMPLE_PHASE, 3), self.extra))
        return _meets(points, times, self.target)

    def coarse(self, steps: int) -> np.ndarray | None:
        """Return the best amplitudes on the coarse grid of ``steps`` steps, or None."""
        return self.solve(self.step * np.arange(steps + 1))

    def refine(self, steps: int, amplitudes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (amplitudes, times) of the shortest refined duration below ``steps``."""
        support = np.flatnonzero(amplitudes > _NEGLIGIBLE)
        fine = self.step / REFINE
        best = amplitudes, self.step * np.arange(steps + 1)
        for total in range(steps * REFINE - 1, (steps - 1) * REFINE - 1, -1):
            centres = np.rint(support * REFINE * total / (steps * REFINE)).astype(int)
            near = np.add.outer(centres, np.arange(-REFINE, REFINE + 1)).ravel()
            indices = np.unique(np.clip(np.concatenate((near, [0, total])), 0, total))
            times = fine * indices
            found = self.solve(times)
            if found is None:
                break
            best = found, times
        return best

    def shortest(self, infeasible: int, limit: int) -> tuple[int, np.ndarray]:
        """Return (steps, amplitudes) of the shortest feasible duration above ``infeasible``."""
        high, found = infeasible, None
        size = max(1, COARSE_PER_PERIOD // 2 - infeasible)
        while found is None:
            high = min(infeasible + size, limit)
            found = self.coarse(high)
            if found is None:
                if high == limit:
                    raise ConfigError(
                        f"no SI shaper up to {MAX_PERIODS} damped periods keeps V <= "
                        f"{self.target / (1.0 - DESIGN_MARGIN):g} over ratios "
                        f"{self.band.ratios[0]:g}..{self.band.ratios[1]:g}, zeta "
                        f"{self.band.zetas[0]:g}..{self.band.zetas[1]:g}: raise the tolerance "
                        "or narrow the band"
                    )
                infeasible, size = high, 2 * size
        while high - infeasible > 1:
            middle = (infeasible + high) // 2
            amplitudes = self.coarse(middle)
            if amplitudes is None:
                infeasible = middle
            else:
                high, found = middle, amplitudes
        return high, found


def _trim(amplitudes: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop negligible impulses, start at 0 s and renormalise to sum 1."""
    kept = amplitudes > _NEGLIGIBLE
    values, moments = amplitudes[kept], times[kept]
    return values / values.sum(), moments - moments[0]


@lru_cache(maxsize=256)
def solve_si(
    width: float, zeta: float, spread: float, tolerance: float
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Return (amplitudes, times) of the SI shaper for wn = 1 rad/s (divide times by wn).

    V <= ``tolerance`` for every frequency ratio in 1 +- width/2 and every damping in
    zeta +- spread (at least 0), on a dense check grid with DESIGN_MARGIN to spare.
    Raises ConfigError if no such shaper is found within MAX_PERIODS damped periods.
    """
    band = SIBand(width, zeta, spread)
    search = _Search(band, tolerance)
    limit = MAX_PERIODS * COARSE_PER_PERIOD
    infeasible = 0  # a single impulse: V = 1 everywhere
    for _ in range(_MAX_ROUNDS):
        steps, coarse = search.shortest(infeasible, limit)
        values, times = _trim(*search.refine(steps, coarse))
        check = _points(band, float(times[-1]), _CHECK_PHASE, 9)
        levels = _levels(values, times, check)
        above = levels > search.target
        if not np.any(above):
            return tuple(float(a) for a in values), tuple(float(t) for t in times)
        search.extra = np.vstack((search.extra, check[above]))
        infeasible = steps - 1
    raise ConfigError(
        f"the SI design for width={width:g}, zeta={zeta:g}, spread={spread:g}, "
        f"tolerance={tolerance:g} did not settle in {_MAX_ROUNDS} exchange rounds"
    )
