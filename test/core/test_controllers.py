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
