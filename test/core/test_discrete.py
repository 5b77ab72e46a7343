"""Tests of core/discrete.py: the vibration-preserving split, offline and streaming shaping."""

import math

import numpy as np
import pytest

from shaped_control.core.discrete import (
    DiscreteShaper,
    StreamingShaper,
    discretize,
    round_to_grid,
    shape_signal,
)
from shaped_control.core.errors import ConfigError
from shaped_control.core.shapers import (
    SHAPERS,
    convolve_shapers,
    custom_shaper,
    design_shaper,
    residual_vibration,
)

WN, ZETA = 10.0, 0.05


def _level(shaper: DiscreteShaper, wn: float = WN, zeta: float = ZETA) -> float:
    return float(residual_vibration(shaper.amplitudes, shaper.times_s, wn, zeta))


def _ramp_wait(count: int, dt_s: float) -> np.ndarray:
    """Ramp from 0 to 1 m over 1 s starting at 0.1 s, then hold: (n, 3) pos/vel/acc."""
    t = np.arange(count) * dt_s
    position = np.clip((t - 0.1) / 1.0, 0.0, 1.0)
    velocity = np.where((t >= 0.1) & (t < 1.1), 1.0, 0.0)
    return np.column_stack((position, velocity, np.zeros(count)))


@pytest.mark.parametrize("dt_s", [1e-3, 1e-2])
@pytest.mark.parametrize("name", ["zv", "zvd", "zvdd", "mzv", "ei2"])
def test_split_keeps_zero_vibration_where_rounding_does_not(name, dt_s):
    shaper = design_shaper(name, WN, ZETA)
    split = discretize(shaper, dt_s)
    assert math.fsum(split.amplitudes) == pytest.approx(1.0, abs=1e-14)
    assert split.delays[0] == 0
    assert np.all(np.diff(split.delays) > 0)
    assert _level(split) < 1e-9
    rounded = _level(round_to_grid(shaper, dt_s))
    # how much rounding loses depends on how close the times fall to the grid: at 1 ms
    # ZV/ZVD/ZVDD lose ~2e-3, MZV 3e-4, 2-hump EI 9e-4; at 10 ms all lose 7e-3 to 2e-2
    assert rounded > (1e-3 if name in ("zv", "zvd", "zvdd") or dt_s > 5e-3 else 1e-4)


def _vector(amplitudes, times_s) -> complex:
    pole = complex(ZETA * WN, WN * math.sqrt(1 - ZETA**2))
    return complex(np.sum(np.asarray(amplitudes) * np.exp(pole * np.asarray(times_s))))


@pytest.mark.parametrize("name", ["ei", "ei3"])
def test_split_keeps_the_hump_vector(name):
    shaper = design_shaper(name, WN, ZETA, tolerance=0.05)
    split = discretize(shaper, 1e-3)
    continuous = _vector(shaper.amplitudes, shaper.times_s)
    discrete = _vector(split.amplitudes, split.times_s)
    # the split keeps each impulse's vector; the renormalisation only scales the sum
    assert abs(np.angle(discrete / continuous)) < 1e-12
    assert _level(split) == pytest.approx(0.05, abs=1e-4)


def test_on_grid_impulses_stay():
    shaper = custom_shaper(
        [0.5, 0.5], [0.0, 0.25], mode=design_shaper("zv", 2 * math.pi, 0.0).modes[0]
    )
    grid = discretize(shaper, 1e-3)
    np.testing.assert_array_equal(grid.delays, [0, 250])
    np.testing.assert_allclose(grid.amplitudes, [0.5, 0.5])


def test_split_without_mode_keeps_sum_and_first_moment():
    shaper = custom_shaper([0.3, 0.7], [0.0, 0.01234])
    grid = discretize(shaper, 1e-3)
    np.testing.assert_array_equal(grid.delays, [0, 12, 13])
    assert float(grid.amplitudes @ grid.times_s) == pytest.approx(0.7 * 0.01234, rel=1e-12)


@pytest.mark.parametrize("dt_s", [1e-3, 1e-2])
def test_convolved_shaper_keeps_every_mode(dt_s):
    both = convolve_shapers(design_shaper("zv", 10.0, ZETA), design_shaper("zvd", 25.0, 0.02))
    grid = discretize(both, dt_s)
    assert _level(grid, 10.0, ZETA) < 1e-9
    assert _level(grid, 25.0, 0.02) < 1e-9


def test_too_coarse_dt_is_refused_with_numbers():
    shaper = design_shaper("zv", WN, ZETA)
    with pytest.raises(
        ConfigError,
        match=r"dt_s=0\.35 is too coarse for the mode wn_rad_s=10, zeta=0\.05: "
        r"the split needs wd\*dt_s < pi, i\.e\. dt_s < 0\.31455",
    ):
        discretize(shaper, 0.35)
    with pytest.raises(ConfigError, match=r"dt_s=0\.0 is out of range for discretize"):
        discretize(shaper, 0.0)


def test_discrete_shaper_validates():
    with pytest.raises(ConfigError, match=r"expected strictly ascending sample delays"):
        DiscreteShaper(np.array([0.5, 0.5]), np.array([1, 2]), 1e-3)
    with pytest.raises(ConfigError, match=r"amplitudes sum to 0\.9"):
        DiscreteShaper(np.array([0.4, 0.5]), np.array([0, 2]), 1e-3)
    grid = DiscreteShaper(np.array([0.5, 0.5]), np.array([0, 2]), 1e-3)
    with pytest.raises(ValueError, match="read-only"):
        grid.amplitudes[0] = 1.0


def test_shape_signal_starts_at_rest_and_keeps_gain():
    grid = discretize(design_shaper("zvd", WN, ZETA), 1e-3)
    signal = np.full((50, 3), 2.0)
    np.testing.assert_allclose(shape_signal(grid, signal), signal, rtol=1e-14)
    ramp = _ramp_wait(3000, 1e-3)
    shaped = shape_signal(grid, ramp)
    assert shaped.shape == ramp.shape
    np.testing.assert_allclose(shaped[-1], ramp[-1], atol=1e-12)
    assert np.all(np.diff(shaped[:, 0]) >= -1e-15)


@pytest.mark.parametrize("name", ["none", "zv", "zvd", "ei3"])
def test_streaming_equals_offline(name):
    grid = discretize(design_shaper(name, WN, ZETA), 1e-3)
    signal = _ramp_wait(2500, 1e-3) + 0.3  # non-zero first sample: the history is filled
    stream = StreamingShaper(grid, channels=3)
    online = np.array([stream.step(sample) for sample in signal])
    np.testing.assert_allclose(online, shape_signal(grid, signal), rtol=0, atol=1e-12)


def test_streaming_returns_independent_samples_and_resets():
    grid = discretize(design_shaper("zv", WN, ZETA), 1e-2)
    stream = StreamingShaper(grid, channels=1)
    first = stream.step(np.array([1.0]))
    stream.step(np.array([5.0]))
    assert first[0] == pytest.approx(1.0, abs=1e-15)
    stream.reset()
    assert stream.step(np.array([3.0]))[0] == pytest.approx(3.0)
    with pytest.raises(ConfigError, match=r"sample of shape \(3,\) is invalid: expected \(1,\)"):
        stream.step(np.zeros(3))


def _max_change(values: np.ndarray) -> float:
    return float(np.max(np.abs(np.diff(values))))


@pytest.mark.parametrize(
    ("before", "after"),
    [(("zv", 10.0), ("zvd", 10.0)), (("zv", 10.0), ("ei2", 8.0)), (("zvd", 12.0), ("zvdd", 10.0))],
)
def test_retarget_to_a_longer_shaper_never_speeds_up_a_ramp(before, after):
    dt_s, switch = 1e-3, 600
    old = discretize(design_shaper(before[0], before[1], ZETA), dt_s)
    new = discretize(design_shaper(after[0], after[1], ZETA), dt_s)
    signal = _ramp_wait(4000, dt_s)
    stream = StreamingShaper(old)
    online = []
    for index, sample in enumerate(signal):
        if index == switch:
            stream.retarget(new)
        online.append(stream.step(sample))
    online = np.array(online)
    without = shape_signal(old, signal)
    # no jump: the largest sample-to-sample change is that of the unswitched output
    for channel in range(3):
        assert _max_change(online[:, channel]) <= _max_change(without[:, channel]) + 1e-12
    # and after both durations the output is the new shaper's, exactly
    settled = switch + max(old.length, new.length)
    np.testing.assert_allclose(online[settled:], shape_signal(new, signal)[settled:], atol=1e-12)
    assert not stream.switching


def test_retarget_to_a_shorter_shaper_has_no_jump():
    dt_s, switch = 1e-3, 700
    old = discretize(design_shaper("zvd", 10.0, ZETA), dt_s)
    new = discretize(design_shaper("zv", 25.0, ZETA), dt_s)
    signal = _ramp_wait(3000, dt_s)
    stream = StreamingShaper(old)
    online = []
    for index, sample in enumerate(signal):
        if index == switch:
            stream.retarget(new)
        online.append(stream.step(sample))
    online = np.array(online)[:, 0]
    ramp_step = 1.0 * dt_s
    # a naive swap jumps by (lag difference) ~ 0.3 s x 1 m/s, i.e. 300 ramp steps;
    # incremental switching changes the rate only: at most twice the ramp's own step
    naive = shape_signal(old, signal)[switch - 1, 0] - shape_signal(new, signal)[switch, 0]
    assert abs(naive) > 100 * ramp_step
    assert _max_change(online) <= 2 * ramp_step + 1e-12
    np.testing.assert_allclose(online[-1], 1.0, atol=1e-12)


def test_repeated_retargets_stack_and_fold():
    dt_s = 1e-3
    shapers = [discretize(design_shaper(name, WN, ZETA), dt_s) for name in ("zv", "zvd", "ei")]
    signal = _ramp_wait(4000, dt_s)
    stream = StreamingShaper(shapers[0])
    online = []
    for index, sample in enumerate(signal):
        if index in (400, 500):
            stream.retarget(shapers[1 if index == 400 else 2])
        online.append(stream.step(sample))
    online = np.array(online)
    assert _max_change(online[:, 0]) <= 2 * dt_s
    np.testing.assert_allclose(online[-1500:], shape_signal(shapers[2], signal)[-1500:], atol=1e-12)


@pytest.mark.parametrize(("before", "after"), [("zv", "zvd"), ("zvd", "zv"), ("ei", "mzv")])
def test_retarget_with_rates_keeps_velocity_the_rate_of_position(before, after):
    dt_s, switch = 1e-3, 600  # mid-ramp: the velocity is not zero there
    old = discretize(design_shaper(before, WN, ZETA), dt_s)
    new = discretize(design_shaper(after, WN, ZETA), dt_s)
    signal = _ramp_wait(4000, dt_s)
    stream = StreamingShaper(old, rates=True)
    online = []
    for index, sample in enumerate(signal):
        if index == switch:
            stream.retarget(new)
        online.append(stream.step(sample))
    online = np.array(online)
    # the sampled ramp has p[k+1] - p[k] = v[k] dt; the shaped one keeps that through the switch
    np.testing.assert_allclose(np.diff(online[:, 0]) / dt_s, online[:-1, 1], atol=1e-9)
    assert _max_change(online[:, 0]) <= 2 * dt_s + 1e-12
    settled = switch + max(old.length, new.length)
    np.testing.assert_allclose(online[settled:], shape_signal(new, signal)[settled:], atol=1e-12)


def test_retarget_refuses_another_grid():
    stream = StreamingShaper(discretize(design_shaper("zv", WN, ZETA), 1e-3))
    with pytest.raises(ConfigError, match=r"dt_s=0\.002 of the new shaper differs"):
        stream.retarget(discretize(design_shaper("zv", WN, ZETA), 2e-3))


def test_every_registry_shaper_discretizes():
    for name in SHAPERS:
        grid = discretize(design_shaper(name, WN, ZETA, order=3), 1e-3)
        assert math.fsum(grid.amplitudes) == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("name", ["zv", "zvd", "ei2"])
def test_linear_placement_keeps_sum_and_first_moment_and_nearly_zero_vibration(name):
    shaper = convolve_shapers(design_shaper(name, WN, ZETA), design_shaper(name, 31.7, 0.02))
    modal, linear = (discretize(shaper, 1e-3, placement) for placement in ("modal", "linear"))
    moment = float(np.dot(shaper.amplitudes, shaper.times_s))  # moments of a convolution add
    assert linear.amplitudes.sum() == pytest.approx(1.0, abs=1e-12)
    assert float(np.dot(linear.amplitudes, linear.times_s)) == pytest.approx(moment, abs=1e-12)
    assert _level(modal) < 1e-9 < _level(linear) < 1e-3  # the split's V: small, not 0
    assert not np.allclose(modal.amplitudes, linear.amplitudes, rtol=0, atol=1e-12)


def test_an_unknown_placement_is_refused():
    with pytest.raises(ConfigError, match=r"placement='grid' is not a shaper placement: .*modal"):
        discretize(design_shaper("zv", WN, ZETA), 1e-3, "grid")
