"""Tests of core/recommend.py: the recommendation meets its band, and nothing shorter does."""

import math

import numpy as np
import pytest

from shaped_control.config import resolve_run
from shaped_control.core.discrete import discretize
from shaped_control.core.errors import ConfigError
from shaped_control.core.recommend import MEET_SLACK, Band, design_space, recommend_shaper
from shaped_control.core.scenario import build_discrete_shaper
from shaped_control.core.shapers import SHAPERS

#: A design "clearly meets" when its worst V is this far below the tolerance; the
#: recommendation must meet within this above it (grids differ in where they sample).
MARGIN = 1e-6

BANDS = [
    pytest.param((Band.around(10.0, 0.05, 0.3), 0.05, None), id="wn+-30%-continuous"),
    pytest.param((Band.around(10.0, 0.05, 0.1, (0.02, 0.08)), 0.05, 1e-3), id="zeta-range-1ms"),
    pytest.param((Band.around(10.0, 0.05, 0.05), 0.02, 1e-3), id="narrow-2%-1ms"),
]


def vibration(amplitudes, times, wn, zeta):
    """V written out here, apart from the core: |sum A_i e^{-zeta wn (T - t_i)} e^{j wd t_i}|."""
    a, t = np.asarray(amplitudes), np.asarray(times)
    wn = np.asarray(wn, float)[:, None]
    decay = np.exp(-zeta * wn * (t[-1] - t))
    phase = wn * math.sqrt(1 - zeta**2) * t
    return np.hypot((a * decay * np.cos(phase)).sum(1), (a * decay * np.sin(phase)).sum(1))


def realised(shaper, dt_s):
    if dt_s is None:
        return np.asarray(shaper.amplitudes), np.asarray(shaper.times_s)
    grid = discretize(shaper, dt_s)
    return grid.amplitudes, grid.times_s


def worst(pair, band, points=4001):
    """The largest V over the band on a grid of this test's own (7 dampings)."""
    frequencies = np.linspace(band.wn_low_rad_s, band.wn_high_rad_s, points)
    zetas = np.linspace(band.zeta_low, band.zeta_high, 7)
    return max(vibration(*pair, frequencies, z).max() for z in zetas)


@pytest.fixture(scope="module", params=BANDS)
def case(request):
    band, tolerance, dt_s = request.param
    return band, tolerance, dt_s, recommend_shaper(band, tolerance, dt_s)


def test_the_recommended_shaper_meets_its_tolerance_over_its_band(case):
    band, tolerance, dt_s, rec = case
    pair = realised(rec.shaper, dt_s)
    assert worst(pair, band) <= tolerance + MARGIN
    assert rec.worst_vibration <= tolerance
    assert rec.duration_s == pytest.approx(float(pair[1][-1]), abs=1e-12)


@pytest.mark.slow
def test_no_shorter_design_of_the_covered_types_meets_it(case):
    band, tolerance, dt_s, rec = case
    space = design_space(band, tolerance)
    assert set(space) == set(SHAPERS)  # every type of the core is covered
    shorter = 0
    for designs in space.values():
        for design in designs:
            try:
                pair = realised(design.build(), dt_s)
            except ConfigError:
                continue  # not buildable (e.g. an EI solve outside its range): not offered
            if pair[1][-1] >= rec.duration_s - 1e-12:
                continue
            shorter += 1
            level = worst(pair, band)
            assert level > tolerance - MARGIN, (design, level, rec.duration_s)
    assert shorter > 20  # the check did look at shorter designs


def test_every_type_is_reported_and_the_winner_is_the_shortest_that_meets(case):
    _, tolerance, _, rec = case
    assert [c.type for c in rec.candidates] == list(SHAPERS)
    meeting = [c for c in rec.candidates if c.meets]
    assert min(c.duration_s for c in meeting) == rec.duration_s
    assert all(c.worst_vibration <= tolerance + MEET_SLACK for c in meeting)
    assert all(c.worst_vibration > tolerance for c in rec.candidates if not c.meets)
    assert rec.type in {c.type for c in meeting}


def test_the_node_parameters_realise_the_recommended_shaper(case):
    _, _, dt_s, rec = case
    config = resolve_run(values={"shaper": rec.params, "/**": {"control_period_s": dt_s or 1e-3}})
    shaper = config.scenario.shaper
    assert shaper.amplitudes == rec.shaper.amplitudes
    assert shaper.times_s == rec.shaper.times_s
    if dt_s is not None:
        node = build_discrete_shaper(config.values["shaper"])
        grid = discretize(rec.shaper, dt_s)
        np.testing.assert_array_equal(node.amplitudes, grid.amplitudes)
        np.testing.assert_array_equal(node.delays, grid.delays)


def test_a_wide_band_needs_more_than_the_paper_shapers():
    # +-30 %: ZV and ZVD (the paper's) leave far more than 5 %; the recommendation does not
    rec = recommend_shaper(Band.around(10.0, 0.05, 0.3), 0.05)
    by_type = {c.type: c for c in rec.candidates}
    assert not by_type["zv"].meets and not by_type["zvd"].meets
    assert by_type["zvd"].worst_vibration > 0.15
    assert rec.type == "si"
    assert rec.duration_s < by_type["ei2"].duration_s < by_type["zvdn"].duration_s


def test_an_impossible_tolerance_names_the_closest():
    with pytest.raises(ConfigError, match=r"no covered shaper keeps V <= 0\.001 .* the closest"):
        recommend_shaper(Band.around(10.0, 0.05, 0.9), 0.001)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Band(12.0, 8.0, 0.05, 0.05), "wn_high_rad_s=8.0 is below wn_low_rad_s=12.0"),
        (lambda: Band(8.0, 12.0, 0.1, 0.05), "zeta_high=0.05 is below zeta_low=0.1"),
        (lambda: Band(0.0, 12.0, 0.0, 0.05), "wn_low_rad_s=0.0 is out of range"),
        (lambda: Band(8.0, 12.0, 0.0, 1.0), "zeta_high=1.0 is out of range"),
        (lambda: Band.around(10.0, 0.05, 1.0), "wn_fraction=1.0 is out of range"),
        (lambda: recommend_shaper(Band.around(10.0, 0.05, 0.1), 0.0), "tolerance=0.0 is out"),
        (lambda: recommend_shaper(Band.around(10.0, 0.05, 0.1), 0.05, -1.0), "dt_s=-1.0 is out"),
    ],
)
def test_bad_bands_and_inputs_are_refused_by_name(make, message):
    with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
        make()


def test_a_mode_too_fast_for_the_control_period_is_named():
    # wd * dt = 5 > pi at 1 ms: no shaper can be put on that grid
    with pytest.raises(ConfigError, match=r"can be realised at dt_s=0\.001 .* change the control"):
        recommend_shaper(Band.around(5000.0, 0.05, 0.1), 0.05, 1e-3)


def test_shapers_too_long_for_the_control_period_are_left_out_and_named():
    # a 0.05 rad/s mode: ZVD lasts 126 s, more than 100,000 samples at 1 ms; MZV fits
    with pytest.raises(ConfigError, match=r"closest is mzv .* \(zvd, zvdd, .*: not realisable"):
        recommend_shaper(Band.around(0.05, 0.05, 0.1), 0.05, 1e-3)
