"""core/jtc_interpolation: the JointTrajectoryController's splines, point by point."""

from __future__ import annotations

import numpy as np
import pytest

from shaped_control.core.errors import ConfigError
from shaped_control.core.jtc_interpolation import Interpolation, JointSamples, Knots, sample

TIMES = np.array([0.0, 0.7, 1.5, 3.0])


def polynomial(coefficients: list[float], t: np.ndarray) -> tuple[np.ndarray, ...]:
    """Position, velocity and acceleration of the polynomial sum c_k t^k at t."""
    p = np.polynomial.Polynomial(coefficients)
    return p(t), p.deriv(1)(t), p.deriv(2)(t)


def test_positions_only_is_linear_with_the_slope_as_velocity():
    positions = np.array([[0.0, 1.0], [1.0, 1.0], [0.5, 3.0], [2.0, 0.0]])
    got = sample(Knots(TIMES, positions), np.array([0.35, 1.1, 2.0]))
    assert Knots(TIMES, positions).interpolation is Interpolation.LINEAR
    np.testing.assert_allclose(got.positions[0], [0.5, 1.0], atol=1e-15)
    np.testing.assert_allclose(got.velocities[1], [-0.5 / 0.8, 2.0 / 0.8], atol=1e-14)
    np.testing.assert_allclose(got.positions[2], [0.5 + 1.5 * 0.5 / 1.5, 3.0 - 3.0 * 0.5 / 1.5])
    assert not got.accelerations.any()


@pytest.mark.parametrize(
    ("degree", "coefficients"),
    [
        (Interpolation.CUBIC, [0.3, -1.0, 2.0, -0.4]),
        (Interpolation.QUINTIC, [0.1, 0.2, -0.5, 0.3, -0.07, 0.01]),
    ],
)
def test_a_polynomial_of_the_splines_degree_is_reproduced_exactly(degree, coefficients):
    p, v, a = polynomial(coefficients, TIMES)
    knots = Knots(
        TIMES, p[:, None], v[:, None], a[:, None] if degree is Interpolation.QUINTIC else None
    )
    assert knots.interpolation is degree
    t = np.linspace(0.0, 2.999, 301)
    got = sample(knots, t)
    for value, expected in zip(
        (got.positions, got.velocities, got.accelerations), polynomial(coefficients, t), strict=True
    ):
        np.testing.assert_allclose(value[:, 0], expected, atol=1e-11)


def test_after_the_last_point_the_last_point_and_before_the_first_the_first():
    knots = Knots(TIMES, np.arange(4.0)[:, None], np.zeros((4, 1)))
    got = sample(knots, np.array([-1.0, 3.0, 10.0]))
    assert got.positions[:, 0].tolist() == [0.0, 3.0, 3.0]
    assert not got.velocities.any()


def test_an_anchor_is_interpolated_to_the_first_point_with_the_points_degree():
    knots = Knots(TIMES + 1.0, np.ones((4, 1)), np.zeros((4, 1)))
    anchor = JointSamples(np.array([0.0]), np.array([0.0]), np.array([5.0]))
    got = sample(knots.with_anchor(0.0, anchor), np.array([0.0, 0.5, 1.0]))
    # cubic from rest at 0 to rest at 1 over 1 s: 3 t^2 - 2 t^3 (the anchor's acceleration is not used)
    np.testing.assert_allclose(got.positions[:, 0], [0.0, 0.5, 1.0], atol=1e-15)
    np.testing.assert_allclose(got.velocities[:, 0], [0.0, 1.5, 0.0], atol=1e-15)


def test_knots_refuse_accelerations_without_velocities_and_unordered_times():
    with pytest.raises(ConfigError, match="accelerations need velocities"):
        Knots(TIMES, np.zeros((4, 1)), None, np.zeros((4, 1)))
    with pytest.raises(ConfigError, match="strictly increasing"):
        Knots(np.array([0.0, 1.0, 1.0]), np.zeros((3, 1)))
