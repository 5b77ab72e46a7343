import numpy as np
import pytest

from shaped_control.core.errors import ConfigError
from shaped_control.core.trajectory import RampWaitReturn


def test_corners_and_plateaus():
    traj = RampWaitReturn(
        amplitude_m=2.0, ramp_s=1.0, wait_s=3.0, return_s=2.0, start_delay_s=0.5, hold_s=1.0
    )
    assert traj.corners_s == (0.5, 1.5, 4.5, 6.5)
    assert traj.duration_s == pytest.approx(7.5)
    assert traj.target_m == 2.0
    assert traj.wait_window_s == (1.5, 4.5)
    samples = traj.sample(np.array([0.0, 0.5, 1.0, 1.5, 3.0, 5.5, 6.5, 7.4]))
    np.testing.assert_allclose(samples[:, 0], [0, 0, 1.0, 2.0, 2.0, 1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(samples[:, 1], [0, 2.0, 2.0, 0.0, 0.0, -1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(samples[:, 2], 0.0)


def test_velocity_is_the_derivative_of_position_with_blends():
    traj = RampWaitReturn(blend_s=0.2)
    t = np.linspace(0.0, traj.duration_s, 20001)
    s = traj.sample(t)
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(s[:, 0], dt)[5:-5], s[5:-5, 1], atol=2e-3)
    np.testing.assert_allclose(np.gradient(s[:, 1], dt)[5:-5], s[5:-5, 2], atol=6.0)
    # the blends keep the displacement: target reached, start recovered
    assert s[:, 0].max() == pytest.approx(traj.target_m)
    assert s[-1, 0] == pytest.approx(0.0, abs=1e-12)
    assert np.abs(s[:, 2]).max() == pytest.approx(1.0 / 0.2)


@pytest.mark.parametrize("blend_s", [0.0, 0.3])
def test_scalar_samples_equal_the_vectorised_ones(blend_s):
    traj = RampWaitReturn(blend_s=blend_s)
    t = np.linspace(-0.5, traj.duration_s + 0.5, 3001)
    vectorised = traj.sample(t)
    scalar = np.array([traj.sample(float(x)) for x in t])
    np.testing.assert_allclose(scalar, vectorised, rtol=0, atol=1e-12)
    assert traj.sample(1).shape == (3,)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"ramp_s": 0.0}, r"ramp_s=0.0 is out of range .* expected ramp_s >= 1e-06"),
        ({"wait_s": -1.0}, r"wait_s=-1.0 is out of range .* expected wait_s >= 0"),
        ({"amplitude_m": float("nan")}, r"amplitude_m=nan is not finite"),
        ({"blend_s": 2.0}, r"blend_s=2.0 is out of range .* expected blend_s <= 1"),
    ],
)
def test_bad_trajectory_inputs(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        RampWaitReturn(**kwargs)
