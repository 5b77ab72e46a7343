"""Exact extra-insensitive (EI) shapers with damping: 1-, 2- and 3-hump, solved numerically.

The undamped closed forms (Singhose, Seering and Singer 1997) are only approximate when the
mode is damped. Here the defining conditions are solved exactly in normalised frequency
(design frequency 1 rad/s; scale the times by 1/wn afterwards) with ``scipy.optimize.fsolve``:

- 1-hump EI: a hump of height Vtol at the design frequency (V = Vtol, dV/dw = 0) and exact
  zeros at two frequencies bracketing it.
- 2-hump EI: an exact zero at the design frequency, two humps of height Vtol and two outer
  zeros.
- 3-hump EI: a hump Vtol at the design frequency, two more humps Vtol and four zeros.

Unknowns are the amplitudes, the times after the first and the hump and zero frequencies;
with the amplitudes summing to 1 the system is square. The start is the undamped closed
form with amplitudes weighted by K^i, and the solution is continued in steps of damping
from zeta = 0. A solve that does not converge raises ConfigError.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.optimize import fsolve

from shaped_control.core.errors import ConfigError

#: A solve is accepted when the residual norm of its conditions is below this.
RESIDUAL_LIMIT = 1e-11
#: Largest step in damping ratio between two continuation solves.
_ZETA_STEP = 0.02
#: Ratio grid on which the starting hump and zero frequencies are located.
_GUESS_RATIOS = np.linspace(0.05, 2.5, 4901)


def _poles(zeta: float) -> complex:
    """Return the pole direction zeta + j sqrt(1 - zeta^2) (times the frequency ratio)."""
    return complex(zeta, math.sqrt(1.0 - zeta * zeta))


def _vector(amplitudes: np.ndarray, times: np.ndarray, ratio: float, zeta: float) -> complex:
    """Return the vibration vector at ``ratio``, referred to the last impulse (|W| = V)."""
    return complex(np.sum(amplitudes * np.exp(ratio * _poles(zeta) * (times - times[-1]))))


def _slope(amplitudes: np.ndarray, times: np.ndarray, ratio: float, zeta: float) -> complex:
    """Return d/d(ratio) of the vibration vector referred to the last impulse."""
    shift = times - times[-1]
    pole = _poles(zeta)
    return complex(np.sum(amplitudes * shift * pole * np.exp(ratio * pole * shift)))


def _zero(amplitudes: np.ndarray, times: np.ndarray, ratio: float, zeta: float) -> list[float]:
    """Return the two conditions of an exact zero at ``ratio``."""
    vector = _vector(amplitudes, times, ratio, zeta)
    return [vector.real, vector.imag]


def _hump(
    amplitudes: np.ndarray, times: np.ndarray, ratio: float, zeta: float, tolerance: float
) -> list[float]:
    """Return the two conditions of a hump of height ``tolerance`` at ``ratio``."""
    vector = _vector(amplitudes, times, ratio, zeta)
    slope = _slope(amplitudes, times, ratio, zeta)
    flat = (vector.conjugate() * slope).real / times[-1]
    return [abs(vector) - tolerance, flat]


def _closed_form(humps: int, tolerance: float) -> np.ndarray:
    """Return the undamped closed-form amplitudes of the ``humps``-hump EI shaper."""
    v = tolerance
    if humps == 1:
        return np.array([(1 + v) / 4, (1 - v) / 2, (1 + v) / 4])
    if humps == 2:
        x = (v * v * (math.sqrt(1 - v * v) + 1)) ** (1 / 3)
        a1 = (3 * x * x + 2 * x + 3 * v * v) / (16 * x)
        return np.array([a1, 0.5 - a1, 0.5 - a1, a1])
    a1 = (1 + 3 * v + 2 * math.sqrt(2 * v * v + 2 * v)) / 16
    a2 = (1 - v) / 4
    return np.array([a1, a2, 1 - 2 * (a1 + a2), a2, a1])


def _extrema(amplitudes: np.ndarray, times: np.ndarray, zeta: float) -> tuple[list, list]:
    """Return the ratios of the local minima and maxima of V on the guess grid."""
    exponent = np.outer(_GUESS_RATIOS, _poles(zeta) * (times - times[-1]))
    level = np.abs(np.exp(exponent) @ amplitudes)
    inner = level[1:-1]
    minima = _GUESS_RATIOS[1:-1][(inner < level[:-2]) & (inner < level[2:])]
    maxima = _GUESS_RATIOS[1:-1][(inner > level[:-2]) & (inner > level[2:])]
    return list(minima), list(maxima)


def _frequency_guess(humps: int, amplitudes: np.ndarray, times: np.ndarray) -> list[float]:
    """Return the starting (hump ratios, zero ratios) of the free frequencies, undamped."""
    minima, maxima = _extrema(amplitudes, times, 0.0)
    below = [m for m in minima if m < 0.999][::-1]
    above = [m for m in minima if m > 1.001]
    hump_below = [m for m in maxima if m < 0.999][::-1]
    hump_above = [m for m in maxima if m > 1.001]
    humps_found = min(len(hump_below), len(hump_above)) >= 1 or humps == 1
    if min(len(below), len(above)) < humps - humps // 2 or not humps_found:
        raise ConfigError(
            f"cannot start the {humps}-hump EI solve: the undamped closed form has too few "
            "zeros and humps on the guess grid (tolerance too small?)"
        )
    if humps == 1:
        return [below[0], above[0]]
    if humps == 2:
        return [hump_below[0], hump_above[0], below[0], above[0]]
    return [hump_below[0], hump_above[0], below[1], below[0], above[0], above[1]]


def _conditions(unknowns: np.ndarray, humps: int, zeta: float, tolerance: float) -> list[float]:
    """Return the residuals of the ``humps``-hump EI conditions for ``unknowns``."""
    count = humps + 2
    amplitudes = unknowns[:count]
    times = np.concatenate(([0.0], unknowns[count : 2 * count - 1]))
    free = unknowns[2 * count - 1 :]
    residual = [float(np.sum(amplitudes)) - 1.0]
    if humps == 2:
        residual += _zero(amplitudes, times, 1.0, zeta)
        hump_ratios, zero_ratios = free[:2], free[2:]
    else:
        residual += _hump(amplitudes, times, 1.0, zeta, tolerance)
        hump_ratios, zero_ratios = free[: humps - 1], free[humps - 1 :]
    for ratio in hump_ratios:
        residual += _hump(amplitudes, times, ratio, zeta, tolerance)
    for ratio in zero_ratios:
        residual += _zero(amplitudes, times, ratio, zeta)
    return residual


def _undamped_start(humps: int, tolerance: float) -> np.ndarray:
    """Return the unknowns of the undamped closed form (amplitudes, times, frequencies)."""
    amplitudes = _closed_form(humps, tolerance)
    times = np.arange(humps + 2) * math.pi
    return np.concatenate((amplitudes, times[1:], _frequency_guess(humps, amplitudes, times)))


def _damped_start(previous: np.ndarray, humps: int, zeta_from: float, zeta_to: float) -> np.ndarray:
    """Return a continuation start: times rescaled to the new damped period, amplitudes K^i."""
    count = humps + 2
    start = previous.copy()
    stretch = math.sqrt(1 - zeta_from**2) / math.sqrt(1 - zeta_to**2)
    start[count : 2 * count - 1] *= stretch
    decay = math.exp(
        -(zeta_to / math.sqrt(1 - zeta_to**2) - zeta_from / math.sqrt(1 - zeta_from**2)) * math.pi
    )
    weighted = start[:count] * decay ** np.arange(count)
    start[:count] = weighted / weighted.sum()
    return start


def _solve(start: np.ndarray, humps: int, zeta: float, tolerance: float) -> np.ndarray:
    """Solve the conditions from ``start``; raise ConfigError if the solve fails."""
    solution, _info, _flag, _message = fsolve(
        _conditions, start, args=(humps, zeta, tolerance), full_output=True, xtol=1e-13
    )
    norm = float(np.linalg.norm(_conditions(solution, humps, zeta, tolerance)))
    count = humps + 2
    amplitudes = solution[:count]
    times = np.concatenate(([0.0], solution[count : 2 * count - 1]))
    ordered = bool(np.all(np.diff(times) > 0) and np.all(amplitudes > 0))
    if norm > RESIDUAL_LIMIT or not ordered:
        raise ConfigError(
            f"the {humps}-hump EI solve did not converge for zeta={zeta:g}, "
            f"tolerance={tolerance:g}: residual norm {norm:.3g} (limit {RESIDUAL_LIMIT:g}), "
            f"amplitudes positive and times ascending: {ordered}"
        )
    return solution


@lru_cache(maxsize=256)
def solve_ei(
    humps: int, zeta: float, tolerance: float
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Return (amplitudes, times) of the exact ``humps``-hump EI shaper for wn = 1 rad/s.

    Times are in seconds for a natural frequency of 1 rad/s: divide them by wn_rad_s.
    Raises ConfigError if the solver does not converge (residual norm above RESIDUAL_LIMIT,
    or amplitudes not positive, or times not ascending).
    """
    solution = _solve(_undamped_start(humps, tolerance), humps, 0.0, tolerance)
    steps = math.ceil(zeta / _ZETA_STEP)
    reached = 0.0
    for index in range(1, steps + 1):
        target = zeta * index / steps
        start = _damped_start(solution, humps, reached, target)
        solution = _solve(start, humps, target, tolerance)
        reached = target
    count = humps + 2
    times = (0.0, *(float(t) for t in solution[count : 2 * count - 1]))
    return tuple(float(a) for a in solution[:count]), times
