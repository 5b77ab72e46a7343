import numpy as np
import pytest

from shaped_control.core.controllers import (
    Bounds,
    DerivativeOn,
    PIDController,
    PIDGains,
    SMCController,
    SMCParams,
    Switching,
    make_controller,
)
from shaped_control.core.errors import ConfigError

REF = np.array([1.0, 0.5, 0.0])


def test_pid_terms():
    pid = PIDController(PIDGains(kp=2.0, ki=10.0, kd=3.0, umax_n=1e3, integral_limit_n=1e3), 0.1)
    u = pid.step(REF, np.array([0.5, 0.25]))
    # e = 0.5, e' = 0.25, integral = 0.05
    assert u == pytest.approx(2.0 * 0.5 + 10.0 * 0.05 + 3.0 * 0.25)
    pid_m = PIDController(
        PIDGains(kp=0.0, ki=0.0, kd=3.0, derivative_on=DerivativeOn.MEASUREMENT), 0.1
    )
    assert pid_m.step(REF, np.array([0.5, 0.25])) == pytest.approx(-0.75)


def test_pid_derivative_filter_smooths_a_step():
    gains = PIDGains(kp=0.0, ki=0.0, kd=1.0, derivative_filter_s=0.09)
    pid = PIDController(gains, 0.01)
    pid.step(np.zeros(3), np.zeros(2))
    u = pid.step(np.array([0.0, 1.0, 0.0]), np.zeros(2))
    assert u == pytest.approx(0.1)  # alpha = dt / (tau + dt)


def test_pid_saturates_and_does_not_wind_up():
    gains = PIDGains(kp=100.0, ki=50.0, kd=0.0, umax_n=75.0, integral_limit_n=1e6)
    pid = PIDController(gains, 0.01)
    for _ in range(500):
        u = pid.step(REF, np.zeros(2))
        assert abs(u) <= 75.0
    assert pid.saturated
    # the integral held while saturated: once the error vanishes, no windup force remains
    assert abs(pid.step(np.array([0.0, 0, 0]), np.zeros(2))) < 1.0


def test_pid_integral_clamp():
    pid = PIDController(PIDGains(kp=0.0, ki=1.0, kd=0.0, integral_limit_n=2.0, umax_n=75.0), 1.0)
    for _ in range(10):
        u = pid.step(REF, np.zeros(2))
    assert u == pytest.approx(2.0)


def test_smc_equations_9_to_15():
    params = SMCParams(smc_lambda=10.0, eta=0.5, boundary_layer=100.0, umax_n=1e6)
    smc = SMCController(params, 0.001)
    ref = np.array([1.0, 0.5, 2.0])
    x1, v1 = 0.8, 0.1
    u = smc.step(ref, np.array([x1, v1]))
    err, err_rate = x1 - 1.0, v1 - 0.5
    s = err_rate + 10.0 * err
    u_bar = 5.5 * x1 + 0.9 * v1 + 5.0 * 2.0 - 5.0 * 10.0 * err_rate
    big_f = 4.5 * abs(x1) + 0.4 * abs(v1) + 3.0 * 2.0 + 3.0 * 10.0 * abs(err_rate)
    assert u == pytest.approx(u_bar - (big_f + 0.5) * np.clip(s / 100.0, -1, 1))


def test_smc_sign_switching_and_limit():
    smc = SMCController(SMCParams(switching=Switching.SIGN, eta=2.0), 0.001)
    # on the position error alone: s < 0, u = u_bar + K = 0 + eta
    assert smc.step(np.array([1.0, 0.0, 0.0]), np.zeros(2)) == pytest.approx(2.0)
    assert not smc.saturated
    # a velocity error of 1 m/s asks for m1_bar * lambda = 5000 N: clipped at umax
    assert smc.step(np.array([1.0, 1.0, 0.0]), np.zeros(2)) == 75.0
    assert smc.saturated


def test_non_finite_never_reaches_the_actuator():
    for controller in (PIDController(PIDGains(), 0.001), SMCController(SMCParams(), 0.001)):
        u = controller.step(np.array([np.nan, 0.0, 0.0]), np.zeros(2))
        assert np.isfinite(u)
        assert u == 0.0


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (
            lambda: PIDGains(kp=-1.0),
            r"kp=-1.0 is out of range for the PID controller: expected kp >= 0",
        ),
        (lambda: PIDGains(umax_n=0.0), r"umax_n=0.0 is out of range"),
        (lambda: PIDGains(kd=float("nan")), r"kd=nan is not finite"),
        (lambda: SMCParams(smc_lambda=0.0), r"smc_lambda=0.0 is out of range for the sliding-mode"),
        (lambda: SMCParams(boundary_layer=-1.0), r"boundary_layer=-1.0 is out of range"),
        (lambda: SMCParams(m1_kg=Bounds(8.0, 2.0)), r"m1_kg bounds=\(8.0, 2.0\) are reversed"),
    ],
)
def test_bad_controller_parameters(build, message):
    with pytest.raises(ConfigError, match=message):
        build()


def integrator(dt_s=0.001):
    """A pure integrator: u = ki * integral(e dt), ki = 1, far from every limit."""
    gains = PIDGains(kp=0.0, ki=1.0, kd=0.0, integral_limit_n=1e6, umax_n=1e6)
    return PIDController(gains, dt_s)


def test_pid_integrates_over_the_dt_of_each_step():
    pid = integrator(0.001)
    error = np.array([0.5, 0.25])  # e = 0.5 against REF
    assert pid.step(REF, error, dt_s=0.25) == pytest.approx(0.5 * 0.25, rel=1e-12)
    # three periods late, then one on time: the integral holds e * the time that passed
    assert pid.step(REF, error, dt_s=0.003) == pytest.approx(0.5 * 0.253, rel=1e-12)
    assert pid.step(REF, error) == pytest.approx(0.5 * 0.254, rel=1e-12)  # None: nominal


def test_pid_derivative_filter_uses_the_dt_of_the_step():
    gains = PIDGains(kp=0.0, ki=0.0, kd=1.0, derivative_filter_s=0.09)
    pid = PIDController(gains, 0.01)
    pid.step(np.zeros(3), np.zeros(2))
    u = pid.step(np.array([0.0, 1.0, 0.0]), np.zeros(2), dt_s=0.03)
    assert u == pytest.approx(0.03 / (0.09 + 0.03))


def test_smc_takes_the_same_dt_argument_and_has_no_memory():
    smc = SMCController(SMCParams(), 0.001)
    measured = np.array([0.2, 0.1])
    assert smc.step(REF, measured, dt_s=0.5) == smc.step(REF, measured)


@pytest.mark.parametrize(
    "configs",
    [
        [PIDGains(kp=100.0), PIDGains(ki=50.0, integral_limit_n=10.0), PIDGains(kd=5.0, umax_n=20)],
        [SMCParams(smc_lambda=10.0), SMCParams(eta=2.0, boundary_layer=0.5), SMCParams(umax_n=9)],
    ],
    ids=["pid", "smc"],
)
def test_a_batch_of_configs_steps_like_one_controller_each(configs):
    batch = make_controller(configs, 0.01)
    singles = [make_controller(c, 0.01) for c in configs]
    rng = np.random.default_rng(3)
    for _ in range(50):
        reference, measured = rng.normal(size=(3, 3)), rng.normal(size=(3, 2))
        efforts = batch.step(reference, measured)
        expected = [c.step(r, m) for c, r, m in zip(singles, reference, measured, strict=True)]
        np.testing.assert_allclose(efforts, expected, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(batch.saturated, [c.saturated for c in singles])
    np.testing.assert_array_equal(batch.umax_n, [c.umax_n for c in singles])


def test_a_batch_refuses_differing_options_and_invalid_configs():
    with pytest.raises(ConfigError, match=r"derivative_on=.* differs .* PID controller"):
        PIDController([PIDGains(), PIDGains(derivative_on=DerivativeOn.MEASUREMENT)], 0.01)
    with pytest.raises(ConfigError, match=r"m1_kg=.* differs .* sliding-mode controller"):
        SMCController([SMCParams(), SMCParams(m1_kg=Bounds(1.0, 2.0))], 0.01)
    with pytest.raises(ConfigError, match="configs of the PID controller are empty"):
        PIDController([], 0.01)
    with pytest.raises(ConfigError, match="is not a PIDGains"):
        PIDController([PIDGains(), SMCParams()], 0.01)
    pid = PIDController([PIDGains(), PIDGains()], 0.01)
    with pytest.raises(ConfigError, match="batch=3 of the new configs differs from batch=2"):
        pid.update([PIDGains()] * 3)


def test_a_batch_update_keeps_each_integral_force():
    configs = [PIDGains(kp=0.0, kd=0.0, ki=ki) for ki in (10.0, 20.0)]
    pid = make_controller(configs, 0.01)
    for _ in range(5):
        before = pid.step(np.array([[0.1, 0, 0]] * 2), np.zeros((2, 2)))
    pid.update([PIDGains(kp=0.0, kd=0.0, ki=ki) for ki in (40.0, 0.0)])
    after = pid.step(np.zeros((2, 3)), np.zeros((2, 2)))  # no error: only the integral acts
    assert after[0] == pytest.approx(before[0])
    assert after[1] == 0.0  # no integral term any more
