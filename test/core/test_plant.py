import numpy as np
import pytest
import scipy.linalg

from shaped_control.core.errors import ConfigError
from shaped_control.core.plant import (
    Sensor,
    SensorModel,
    TwoMassParams,
    TwoMassPlant,
    actuate,
    expm_each,
)


def test_static_gain_is_one_over_k1():
    params = TwoMassParams()
    a, b = params.state_matrices()
    steady = -np.linalg.solve(a, b)  # x = -A^-1 B u for u = 1 N
    assert steady[0] == pytest.approx(1.0 / 5.5)
    assert steady[2] == pytest.approx(1.0 / 5.5)  # the light spring carries no static load


def test_constant_force_settles_at_the_static_deflection():
    plant = TwoMassPlant(TwoMassParams(), dt_s=0.01)
    state = plant.initial_state()
    for _ in range(20000):
        state = plant.step(state, 11.0)
    assert state[0] == pytest.approx(2.0, abs=1e-6)
    assert state[2] == pytest.approx(2.0, abs=1e-6)


def test_second_mode_is_10_rad_s_with_5_percent_damping():
    params = TwoMassParams()
    mode = params.second_mode
    assert mode.wn_rad_s == pytest.approx(10.0)
    assert mode.zeta == pytest.approx(0.05)
    a, _ = params.state_matrices()
    poles = np.linalg.eigvals(a)
    fast = poles[np.argmax(np.abs(poles))]
    # coupled to m1 the hidden mode moves by about 1%: 10.1 rad/s
    assert abs(fast) == pytest.approx(10.0, rel=0.02)
    assert -fast.real / abs(fast) == pytest.approx(0.05, rel=0.05)


def test_zoh_matches_fine_integration_and_substeps_agree():
    params = TwoMassParams()
    coarse = TwoMassPlant(params, 0.01)
    sub = TwoMassPlant(params, 0.01, substeps=10)
    x0 = np.array([0.1, 0.0, -0.05, 0.2])
    np.testing.assert_allclose(coarse.step(x0, 3.0), sub.step(x0, 3.0), atol=1e-13)
    a, b = params.state_matrices()
    x = x0.copy()
    h = 1e-5
    for _ in range(1000):  # RK4 reference
        f = lambda y: a @ y + b * 3.0  # noqa: E731
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(coarse.step(x0, 3.0), x, atol=1e-10)


def test_batch_equals_single_runs():
    batch = [TwoMassParams(m1_kg=2.0), TwoMassParams(k1_n_m=10.0)]
    plant = TwoMassPlant(batch, 0.001)
    state = np.tile([0.0, 0.1, 0.0, 0.0], (2, 1))
    stepped = plant.step(state, np.array([1.0, -2.0]))
    for i, (p, u) in enumerate(zip(batch, (1.0, -2.0), strict=True)):
        np.testing.assert_allclose(stepped[i], TwoMassPlant(p, 0.001).step(state[i], u), atol=1e-15)


def test_sensor_sees_mass_one_only_with_seeded_noise_and_resolution():
    state = np.array([0.123456, -0.5, 9.0, 9.0])
    exact = Sensor(SensorModel()).measure(state)
    np.testing.assert_array_equal(exact, [0.123456, -0.5])
    quantised = Sensor(SensorModel(resolution_m=0.001, resolution_m_s=0.01)).measure(state)
    np.testing.assert_allclose(quantised, [0.123, -0.5])
    noisy_a = Sensor(SensorModel(noise_pos_m=1e-3, seed=7))
    noisy_b = Sensor(SensorModel(noise_pos_m=1e-3, seed=7))
    readings = np.array([noisy_a.measure(state) for _ in range(2000)])
    np.testing.assert_array_equal(readings[-1], [noisy_b.measure(state) for _ in range(2000)][-1])
    assert readings[:, 0].std() == pytest.approx(1e-3, rel=0.1)
    np.testing.assert_array_equal(readings[:, 1], -0.5)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"m1_kg": 0.0}, r"m1_kg=0.0 is out of range for the two-mass plant: expected m1_kg > 0"),
        ({"k2_n_m": -1.0}, r"k2_n_m=-1.0 is out of range"),
        ({"b1_n_s_m": float("inf")}, r"b1_n_s_m=inf is not finite"),
    ],
)
def test_bad_plant_parameters(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        TwoMassParams(**kwargs)


def test_bad_substeps_and_sensor():
    with pytest.raises(ConfigError, match=r"substeps=0 is out of range"):
        TwoMassPlant(TwoMassParams(), 0.001, substeps=0)
    with pytest.raises(ConfigError, match=r"noise_pos_m=-1.0 is out of range for the sensor"):
        SensorModel(noise_pos_m=-1.0)


def test_the_actuator_clamps_at_its_limit_and_says_so():
    assert actuate(80.0, 75.0) == (75.0, True)
    assert actuate(-80.0, 75.0) == (-75.0, True)
    assert actuate(75.0, 75.0) == (75.0, False)  # at the limit: applied as asked
    applied, clamped = actuate(-3.5, 75.0)
    assert (applied, clamped) == (-3.5, False)
    assert type(applied) is float  # the plant node's path: plain floats, no numpy
    applied, clamped = actuate(np.array([80.0, -3.5, -90.0]), np.array([75.0, 75.0, 5.0]))
    np.testing.assert_array_equal(applied, [75.0, -3.5, -5.0])
    np.testing.assert_array_equal(clamped, [True, False, True])


def _one_plant_step(params: TwoMassParams, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The exact step of one plant as ``zoh`` took it before the batch: scipy's expm alone."""
    a, b = params.state_matrices()
    block = np.zeros((5, 5))
    block[:4, :4], block[:4, 4] = a, b
    expm = scipy.linalg.expm(block * dt_s)
    return expm[:4, :4], expm[:4, 4]


@pytest.mark.parametrize("dt_s", [1e-4, 1e-3, 0.05, 0.4])  # the last two square (s > 0)
def test_a_batch_of_random_plants_is_discretised_with_the_bits_of_each_alone(dt_s):
    rng = np.random.default_rng(23)
    nominal = np.array([5.0, 0.1, 5.5, 10.0, 0.9, 0.1])
    batch = [TwoMassParams(*(nominal * rng.uniform(0.1, 3.0, 6))) for _ in range(300)]
    batch += [TwoMassParams(k1_n_m=0.0, b1_n_s_m=0.0, b2_n_s_m=0.0), batch[0]]
    ad, bd = TwoMassPlant(batch, dt_s).substep_matrices
    assert ad.flags.c_contiguous and bd.flags.c_contiguous
    for row, params in enumerate(batch):
        one_ad, one_bd = _one_plant_step(params, dt_s)
        assert np.array_equal(ad[row], one_ad) and np.array_equal(bd[row], one_bd), row


def test_expm_each_gives_scipy_bits_for_what_it_treats_apart():
    rng = np.random.default_rng(5)
    stack = rng.normal(size=(6, 5, 5)) * [[[0.1]], [[3.0]], [[1.0]], [[0.5]], [[8.0]], [[1.0]]]
    stack[2] = np.triu(stack[2])  # upper triangular, diagonal: scipy's own branches
    stack[3] = np.diag(np.diag(stack[3]))
    for matrix, each in zip(stack, expm_each(stack), strict=True):
        assert np.array_equal(each, scipy.linalg.expm(matrix))
    assert np.array_equal(expm_each(stack[4]), scipy.linalg.expm(stack[4]))
