"""Tests of core/shapers.py: the paper's numbers, registry-wide invariants, robustness."""

import math

import numpy as np
import pytest

from shaped_control.core.errors import ConfigError
from shaped_control.core.shapers import (
    SHAPERS,
    Mode,
    convolve_shapers,
    custom_shaper,
    design_shaper,
    insensitivity_band,
    residual_vibration,
    sensitivity_curve,
)

WN = 10.0


def _zetas(name: str) -> list[float]:
    """Several damping ratios inside a registry row's range."""
    span = SHAPERS[name].zeta_range
    high = min(span.high, 0.9)
    return [span.low, 0.05, 0.5 * (span.low + high), high - 1e-9 if span.high_open else high]


CASES = [
    (name, zeta, tolerance)
    for name, spec in SHAPERS.items()
    for zeta in _zetas(name)
    for tolerance in (
        (spec.tolerance_range.low, 0.05, spec.tolerance_range.high)
        if spec.tolerance_range
        else (0.05,)
    )
]


def test_zv_matches_paper_eq8():
    shaper = design_shaper("zv", WN, 0.05)
    np.testing.assert_allclose(shaper.times_s, [0, 0.3146], atol=5e-5)
    np.testing.assert_allclose(shaper.amplitudes, [0.5392, 0.4608], atol=5e-5)


def test_zvd_matches_paper_eq16():
    shaper = design_shaper("zvd", WN, 0.05)
    np.testing.assert_allclose(shaper.times_s, [0, 0.3146, 0.6291], atol=5e-5)
    np.testing.assert_allclose(shaper.amplitudes, [0.2908, 0.4969, 0.2123], atol=5e-5)


@pytest.mark.parametrize(("name", "zeta", "tolerance"), CASES)
def test_registry_invariants(name, zeta, tolerance):
    spec = SHAPERS[name]
    shaper = design_shaper(name, WN, zeta, tolerance=tolerance, order=3)
    assert shaper.name == name
    assert math.fsum(shaper.amplitudes) == pytest.approx(1.0, abs=1e-12)
    assert shaper.times_s[0] == 0.0
    assert np.all(np.diff(shaper.times_s) > 0)
    level = residual_vibration(shaper.amplitudes, shaper.times_s, WN, zeta)
    assert spec.design_residual.holds(float(level), tolerance), level


@pytest.mark.parametrize("order", [0, 1, 2, 5])
def test_zvdn_orders_match_named_shapers(order):
    shaper = design_shaper("zvdn", WN, 0.05, order=order)
    assert len(shaper.amplitudes) == order + 2
    named = {0: "zv", 1: "zvd", 2: "zvdd"}.get(order)
    if named:
        reference = design_shaper(named, WN, 0.05)
        np.testing.assert_allclose(shaper.amplitudes, reference.amplitudes, rtol=1e-14)
        np.testing.assert_allclose(shaper.times_s, reference.times_s, rtol=1e-14)


@pytest.mark.parametrize("order", [1, 2, 4])
def test_zvdn_derivatives_vanish(order):
    shaper = design_shaper("zvdn", WN, 0.05, order=order)
    step = 1e-3
    around = residual_vibration(shaper.amplitudes, shaper.times_s, WN * (1 + step), 0.05)
    # n derivative constraints: V grows like step^(n+1)
    assert around < 10 * step ** (order + 1)


def test_mzv_is_exact_with_damping():
    shaper = design_shaper("mzv", WN, 0.2)
    period = 2 * math.pi / (WN * math.sqrt(1 - 0.04))
    np.testing.assert_allclose(shaper.times_s, [0, 0.375 * period, 0.75 * period])
    assert residual_vibration(shaper.amplitudes, shaper.times_s, WN, 0.2) < 1e-12


# Singhose, Seering and Singer (1997), "Input shaping for vibration reduction with
# specified insensitivity to modeling errors", and Singhose (2009) review: widths of the
# band where V <= 5 % (undamped): ZV 0.06, ZVD 0.29 (0.2868 exactly), ZVDD 0.48
# (4/pi asin(0.05^(1/3)) = 0.4797; quoted as ~0.47), EI 0.40, 2-hump EI 0.73, 3-hump EI 0.97.
LITERATURE_WIDTHS = [
    ("zv", 0.0637, 0.002),
    ("zvd", 0.2868, 0.002),
    ("zvdd", 0.4797, 0.01),
    ("ei", 0.40, 0.005),
    ("ei2", 0.73, 0.01),
    ("ei3", 0.97, 0.01),
]


@pytest.mark.parametrize(("name", "width", "slack"), LITERATURE_WIDTHS)
def test_insensitivity_matches_literature(name, width, slack):
    band = insensitivity_band(design_shaper(name, WN, 0.0, tolerance=0.05), 0.05)
    assert band.width == pytest.approx(width, abs=slack)
    assert band.low_ratio < 1 < band.high_ratio


@pytest.mark.parametrize("name", ["zv", "zvd", "zvdd", "ei", "ei2", "ei3"])
def test_damping_keeps_the_band(name):
    undamped = insensitivity_band(design_shaper(name, WN, 0.0), 0.05).width
    damped = insensitivity_band(design_shaper(name, WN, 0.05), 0.05).width
    assert damped == pytest.approx(undamped, rel=0.12)


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.2])
@pytest.mark.parametrize("name", ["ei", "ei2", "ei3"])
def test_ei_family_stays_below_tolerance_in_band(name, zeta):
    zeta = min(zeta, SHAPERS[name].zeta_range.high)
    shaper = design_shaper(name, WN, zeta, tolerance=0.05)
    band = insensitivity_band(shaper, 0.05)
    ratios = np.linspace(band.low_ratio, band.high_ratio, 4001)
    assert np.max(sensitivity_curve(shaper, zeta, ratios)) <= 0.05 + 1e-9
    # the band edges are zeros-and-humps wide: V rises just outside them
    outside = sensitivity_curve(shaper, zeta, [band.low_ratio - 0.01, band.high_ratio + 0.01])
    assert np.all(outside > 0.05)


def test_ei_is_exact_with_damping_not_undamped_formula():
    zeta, tolerance = 0.1, 0.05
    shaper = design_shaper("ei", WN, zeta, tolerance=tolerance)
    # the hump sits at the design frequency: dV/dw = 0 there
    step = 1e-5
    levels = sensitivity_curve(shaper, zeta, [1 - step, 1.0, 1 + step])
    assert levels[1] == pytest.approx(tolerance, abs=1e-10)
    assert abs(levels[2] - levels[0]) / (2 * step) < 1e-5
    assert np.all(levels[[0, 2]] <= levels[1])


def test_none_is_identity():
    shaper = design_shaper("none", WN, 0.05)
    assert shaper.amplitudes == (1.0,)
    assert shaper.times_s == (0.0,)
    assert insensitivity_band(shaper, 0.05).width == 0.0


def test_residual_vibration_is_vectorised_and_matches_definition():
    shaper = design_shaper("zv", WN, 0.05)
    frequencies = np.array([[5.0, 10.0], [15.0, 30.0]])
    levels = residual_vibration(shaper.amplitudes, shaper.times_s, frequencies, 0.05)
    assert levels.shape == (2, 2)
    wn = 15.0
    wd = wn * math.sqrt(1 - 0.05**2)
    terms = [
        a * math.exp(0.05 * wn * t) * complex(math.cos(wd * t), math.sin(wd * t))
        for a, t in zip(shaper.amplitudes, shaper.times_s, strict=True)
    ]
    expected = math.exp(-0.05 * wn * shaper.times_s[-1]) * abs(sum(terms))
    assert levels[1, 0] == pytest.approx(expected, rel=1e-12)
    assert residual_vibration([1.0], [0.0], WN, 0.05) == pytest.approx(1.0)


def test_convolved_two_modes_cancel_both():
    first, second = design_shaper("zv", 10.0, 0.05), design_shaper("zv", 25.0, 0.05)
    both = convolve_shapers(first, second)
    assert both.name == "zv*zv"
    assert both.factors == (first, second)
    assert both.modes == first.modes + second.modes
    levels = residual_vibration(both.amplitudes, both.times_s, [10.0, 25.0], 0.05)
    assert np.all(levels < 1e-12)
    assert math.fsum(both.amplitudes) == pytest.approx(1.0)
    assert both.duration_s == pytest.approx(first.duration_s + second.duration_s)


def test_convolution_merges_coincident_impulses():
    zv = design_shaper("zv", 10.0, 0.0)
    zvd = design_shaper("zvd", 20.0, 0.0)
    both = convolve_shapers(zv, zvd)
    # 2 x 3 = 6 products, of which two land at Td(10)/2 = Td(20): 5 impulses
    assert len(both.times_s) == 5
    assert np.all(np.diff(both.times_s) > 1e-12)
    nested = convolve_shapers(convolve_shapers(zv, zv), zvd)
    assert [part.name for part in nested.factors] == ["zv", "zv", "zvd"]
    assert convolve_shapers(zv) is zv


def test_custom_shaper_sorts_merges_and_normalises():
    shaper = custom_shaper([0.25, 0.5, 0.25 + 5e-7], [0.2, 0.0, 0.2 + 1e-13])
    assert shaper.times_s == (0.0, 0.2)
    assert math.fsum(shaper.amplitudes) == 1.0
    assert shaper.modes == ()
    with_mode = custom_shaper([0.5, 0.5], [0.0, 0.1], mode=Mode(10.0, 0.0))
    assert with_mode.modes == (Mode(10.0, 0.0),)


BAD_DESIGNS = [
    (("zv", 0.0, 0.05), {}, r"wn_rad_s=0\.0 is out of range for ZV: expected wn_rad_s > 0"),
    (("zv", -3.0, 0.05), {}, r"wn_rad_s=-3\.0 is out of range"),
    (("zv", float("nan"), 0.05), {}, r"wn_rad_s=nan is not finite"),
    (("zv", 10.0, float("inf")), {}, r"zeta=inf is not finite"),
    (("ei", 10.0, 1.2), {}, r"zeta=1\.2 is out of range for EI: expected 0 <= zeta <= 0\.3"),
    (
        ("ei2", 10.0, 0.25),
        {},
        r"zeta=0\.25 is out of range for 2-hump EI: expected 0 <= zeta <= 0\.2",
    ),
    (("ei3", 10.0, -0.1), {}, r"zeta=-0\.1 is out of range for 3-hump EI"),
    (("zvd", 10.0, 1.0), {}, r"zeta=1\.0 is out of range for ZVD: expected 0 <= zeta < 1"),
    (
        ("ei", 10.0, 0.05),
        {"tolerance": 0.0},
        r"tolerance=0\.0 is out of range for EI: expected 0\.001 <= tolerance <= 0\.2",
    ),
    (("ei", 10.0, 0.05), {"tolerance": 1.5}, r"tolerance=1\.5 is out of range for EI"),
    (
        ("ei3", 10.0, 0.05),
        {"tolerance": 0.18},
        r"tolerance=0\.18 is out of range for 3-hump EI: expected 0\.001 <= tolerance <= 0\.15",
    ),
    (("ei", 10.0, 0.05), {"tolerance": float("nan")}, r"tolerance=nan is not finite"),
    (
        ("zvdn", 10.0, 0.05),
        {"order": -1},
        r"order=-1 is out of range for ZV-D\^n: expected 0 <= order <= 20",
    ),
    (("zvdn", 10.0, 0.05), {"order": 2.5}, r"order=2\.5 is not an integer for ZV-D\^n"),
    (("zvdn", 10.0, 0.05), {"order": None}, r"order=None is not an integer for ZV-D\^n"),
    (("zvdn", 10.0, 0.05), {"order": True}, r"order=True is not an integer"),
    (
        ("zvx", 10.0, 0.05),
        {},
        r"name='zvx' is not a known choice for a shaper: expected one of none, zv, zvd",
    ),
]


@pytest.mark.parametrize(("args", "kwargs", "message"), BAD_DESIGNS)
def test_bad_design_inputs(args, kwargs, message):
    with pytest.raises(ConfigError, match=message):
        design_shaper(*args, **kwargs)


def test_unknown_name_lists_every_registry_name():
    with pytest.raises(ConfigError) as error:
        design_shaper("zvx", WN, 0.05)
    assert all(name in str(error.value) for name in SHAPERS)


BAD_CUSTOM = [
    (([0.5, 0.5], [0.0]), r"same length"),
    (([], []), r"non-empty"),
    (([0.5, float("nan")], [0.0, 0.1]), r"amplitudes\[1\]=nan is not finite"),
    (([0.5, 0.5], [0.0, float("inf")]), r"times_s\[1\]=inf is not finite"),
    (
        ([0.5, 0.5], [0.0, -0.1]),
        r"times_s\[1\]=-0\.1 is out of range for a custom shaper: expected >= 0",
    ),
    (([0.5, 0.6], [0.0, 0.1]), r"amplitudes sum to 1\.1 .*expected 1 within 1e-06"),
    (([0.5, 0.5], [0.1, 0.2]), r"expected strictly ascending times starting at 0 s"),
]


@pytest.mark.parametrize(("args", "message"), BAD_CUSTOM)
def test_bad_custom_inputs(args, message):
    with pytest.raises(ConfigError, match=message):
        custom_shaper(*args)


def test_bad_mode_and_analysis_inputs():
    with pytest.raises(
        ConfigError, match=r"zeta=1\.0 is out of range for a mode: expected 0 <= zeta < 1"
    ):
        Mode(10.0, 1.0)
    with pytest.raises(ConfigError, match=r"wn_rad_s=-1\.0 is out of range for a mode"):
        Mode(-1.0, 0.0)
    with pytest.raises(ConfigError, match=r"wn_rad_s\[1\]=0\.0 is out of range"):
        residual_vibration([1.0], [0.0], np.array([1.0, 0.0]), 0.0)
    with pytest.raises(ConfigError, match=r"tolerance=1\.0 is out of range for a band"):
        insensitivity_band(design_shaper("zv", WN, 0.0), 1.0)
    with pytest.raises(ConfigError, match=r"has no design mode: pass wn_rad_s"):
        sensitivity_curve(custom_shaper([1.0], [0.0]), 0.0, [1.0])
    with pytest.raises(ConfigError, match=r"needs at least one shaper"):
        convolve_shapers()
