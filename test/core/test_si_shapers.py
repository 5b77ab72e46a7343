"""Tests of core/si_shapers.py and the si registry row: V <= Vtol over the band, and short."""

import math

import numpy as np
import pytest

from shaped_control.config import resolve_run
from shaped_control.core import si_shapers
from shaped_control.core.discrete import discretize
from shaped_control.core.errors import ConfigError
from shaped_control.core.shapers import design_shaper, insensitivity_band
from shaped_control.core.si_shapers import COARSE_PER_PERIOD, REFINE, solve_si

WN = 10.0


def vibration(amplitudes, times, wn, zeta):
    """V written out here, apart from the core: |sum A_i e^{-zeta wn (T - t_i)} e^{j wd t_i}|."""
    a, t = np.asarray(amplitudes), np.asarray(times)
    wn = np.asarray(wn, float)[:, None]
    decay = np.exp(-zeta * wn * (t[-1] - t))
    phase = wn * math.sqrt(1 - zeta**2) * t
    return np.hypot((a * decay * np.cos(phase)).sum(1), (a * decay * np.sin(phase)).sum(1))


def worst_over(shaper_or_pair, low, high, zetas, points=6001):
    amplitudes, times = shaper_or_pair
    frequencies = np.linspace(low, high, points)
    return max(vibration(amplitudes, times, frequencies, z).max() for z in zetas)


@pytest.mark.parametrize(
    ("width", "zeta", "spread", "tolerance"),
    [(0.4, 0.0, 0.0, 0.05), (0.6, 0.05, 0.0, 0.05), (0.3, 0.05, 0.04, 0.02), (0.8, 0.1, 0.0, 0.1)],
)
def test_si_keeps_v_under_the_tolerance_over_its_whole_band(width, zeta, spread, tolerance):
    shaper = design_shaper(
        "si", WN, zeta, tolerance=tolerance, si_width=width, si_zeta_spread=spread
    )
    assert math.fsum(shaper.amplitudes) == pytest.approx(1.0, abs=1e-12)
    assert min(shaper.amplitudes) > 0 and shaper.times_s[0] == 0.0
    zetas = np.linspace(max(0.0, zeta - spread), zeta + spread, 11)
    low, high = WN * (1 - width / 2), WN * (1 + width / 2)
    pair = (shaper.amplitudes, shaper.times_s)
    assert worst_over(pair, low, high, zetas) <= tolerance
    # and it uses its band: just outside, V is above the tolerance on some side
    outside = np.array([WN * (1 - width / 2) * 0.97, WN * (1 + width / 2) * 1.03])
    assert max(vibration(*pair, outside, z).max() for z in zetas) > tolerance


@pytest.mark.parametrize("name", ["ei", "ei2", "ei3"])
def test_si_is_no_longer_than_an_ei_shaper_over_the_ei_band(name):
    # The EI family is the classic answer for its own insensitivity band (undamped: symmetric
    # about 1); a shortest-duration design for the same band may not be longer.
    ei = design_shaper(name, 1.0, 0.0, tolerance=0.05)
    band = insensitivity_band(ei, 0.05)
    width = 2 * min(1 - band.low_ratio, band.high_ratio - 1)
    _, times = solve_si(width, 0.0, 0.0, 0.05)
    # within two steps of the fine grid: one for the grid, one for the design margin (the
    # EI humps touch 5 % exactly, SI stays 1e-4 below)
    grid_step = 2 * math.pi / (COARSE_PER_PERIOD * REFINE)
    assert times[-1] <= ei.duration_s + 2 * grid_step, (times[-1], ei.duration_s)


def test_si_for_a_single_frequency_is_shorter_than_zv():
    # V <= 5 % at one frequency asks less than ZV's V = 0: a shorter sequence does it.
    zv = design_shaper("zv", WN, 0.05)
    si = design_shaper("si", WN, 0.05, tolerance=0.05, si_width=0.0)
    assert si.duration_s < zv.duration_s
    assert vibration(si.amplitudes, si.times_s, [WN], 0.05)[0] <= 0.05


def test_si_is_wider_than_ei_for_the_same_duration_class():
    # SI designed for a band wider than EI's at 5 % keeps it, where EI does not.
    si = design_shaper("si", WN, 0.05, tolerance=0.05, si_width=0.6)
    ei = design_shaper("ei", WN, 0.05, tolerance=0.05)
    low, high = 0.7 * WN, 1.3 * WN
    assert worst_over((si.amplitudes, si.times_s), low, high, [0.05]) <= 0.05
    assert worst_over((ei.amplitudes, ei.times_s), low, high, [0.05]) > 0.1
    assert si.duration_s < design_shaper("ei2", WN, 0.05, tolerance=0.05).duration_s


def test_the_design_is_deterministic():
    first = solve_si(0.5, 0.05, 0.02, 0.03)
    solve_si.cache_clear()
    assert solve_si(0.5, 0.05, 0.02, 0.03) == first


def test_realised_at_the_control_period_it_still_meets_the_band():
    shaper = design_shaper("si", WN, 0.05, tolerance=0.05, si_width=0.6)
    grid = discretize(shaper, 1e-3)
    assert np.all(grid.amplitudes > 0)
    assert worst_over((grid.amplitudes, grid.times_s), 7.0, 13.0, [0.05]) <= 0.05 + 1e-4


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"si_width": 1.5}, "si_width=1.5 is out of range for SI: expected 0 <= si_width <= 1"),
        ({"si_width": -0.1}, "si_width=-0.1 is out of range"),
        ({"si_zeta_spread": 0.3}, "si_zeta_spread=0.3 is out of range"),
        ({"si_width": float("nan")}, "si_width=nan is not finite for SI"),
        ({"tolerance": 0.5}, "tolerance=0.5 is out of range for SI"),
    ],
)
def test_bad_si_inputs_are_refused_by_name(kwargs, message):
    with pytest.raises(ConfigError, match=message.replace(".", r"\.").replace("(", r"\(")):
        design_shaper("si", WN, 0.05, **kwargs)


def test_the_node_parameters_build_the_si_shaper():
    values = {"shaper": {"type": "si", "si_width": 0.5, "si_zeta_spread": 0.02, "tolerance": 0.03}}
    shaper = resolve_run(values=values).scenario.shaper
    direct = design_shaper("si", 10.0, 0.05, tolerance=0.03, si_width=0.5, si_zeta_spread=0.02)
    assert shaper.amplitudes == direct.amplitudes and shaper.times_s == direct.times_s
    with pytest.raises(ConfigError, match=r"shaper\.si_width=2\.0 is out of range"):
        resolve_run(values={"shaper": {"type": "si", "si_width": 2.0}})


def test_a_band_beyond_the_search_is_refused_with_the_reason(monkeypatch):
    # 30 % either side at 5 % takes 1.32 damped periods; a search of one cannot do it
    monkeypatch.setattr(si_shapers, "MAX_PERIODS", 1)
    solve_si.cache_clear()
    with pytest.raises(ConfigError, match=r"no SI shaper up to 1 damped periods keeps V <= 0\.05"):
        solve_si(0.6, 0.05, 0.0, 0.05)
    solve_si.cache_clear()
