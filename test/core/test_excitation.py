"""Bounded excitation and verification plans: no sample ever leaves the limits given."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shaped_control.core.discrete import DiscreteShaper, discretize
from shaped_control.core.errors import ConfigError
from shaped_control.core.excitation import (
    JointLimits,
    VerifyTiming,
    check_within,
    excitation_plan,
    move,
    target,
    verification_plan,
    window_slice,
)
from shaped_control.core.shapers import design_shaper

DT_S = 0.01
LIMITS = JointLimits(-1.0, 1.5, 0.5, 1.0)


def assert_within(samples: np.ndarray, limits: JointLimits, dt_s: float) -> None:
    """The bounds recomputed here, from rest before to rest after (not by check_within)."""
    p = np.concatenate(([samples[0]], samples, [samples[-1]]))
    assert p.min() >= limits.low and p.max() <= limits.high
    assert np.max(np.abs(np.diff(p))) / dt_s <= limits.max_velocity * (1 + 1e-9)
    assert np.max(np.abs(np.diff(p, 2))) / dt_s**2 <= limits.max_acceleration * (1 + 1e-9)


@pytest.mark.parametrize(
    ("start", "end", "limits", "dt_s"),
    [
        (0.0, 1.0, LIMITS, DT_S),  # trapezoid
        (0.2, 0.21, LIMITS, DT_S),  # triangle, shorter than a period of ramp
        (1.5, -1.0, LIMITS, 0.001),  # the whole span, downward
        (0.0, 3.0, JointLimits(-4.0, 4.0, 2.0, 0.3), 0.004),
        (0.1, 0.35, JointLimits(-1.0, 1.0, 1e-2, 50.0), 0.002),  # velocity-limited
    ],
)
def test_a_move_keeps_span_velocity_and_acceleration_and_ends_at_rest_on_target(
    start, end, limits, dt_s
):
    samples = move(start, end, limits, dt_s)
    assert samples[0] == start and samples[-1] == end
    assert_within(samples, limits, dt_s)
    check_within(samples, limits, dt_s, "the move")
    lower_bound_s = abs(end - start) / limits.max_velocity
    assert (len(samples) - 1) * dt_s >= lower_bound_s


@pytest.mark.parametrize("name", ["zv", "zvd", "zvdd", "ei"])
def test_the_verification_shaped_and_unshaped_keeps_the_limits(name):
    shapers = {name: discretize(design_shaper(name, 3.11, 0.01), DT_S)}
    if name != "zv":
        shapers["zv"] = discretize(design_shaper("zv", 3.11, 0.01), DT_S)
    plan = verification_plan(0.2, LIMITS, 0.5, shapers, VerifyTiming(5.0, 10.0))
    samples = plan.positions()
    assert_within(samples, LIMITS, DT_S)
    assert samples[0] == 0.2 and samples[-1] == 0.7  # it ends where the unshaped move went
    ends = {k: samples[window_slice(plan, k)] for k in (*shapers, "unshaped")}
    for part in ends.values():  # every window: at rest at the move's end
        assert np.ptp(part) == 0.0 and part[0] == pytest.approx(0.7, abs=1e-12)
    lengths = {k: window_slice(plan, k).stop - window_slice(plan, k).start for k in ends}
    assert len(set(lengths.values())) == 1 == len({plan.marks["window_start"]})


def test_the_excitation_goes_to_the_roomier_side_and_stays_in_the_span():
    plan = excitation_plan(1.4, LIMITS, DT_S, 0.3, 2.0)
    samples = plan.positions()
    assert samples[-1] == pytest.approx(1.1) and samples[plan.marks["end"]] == samples[-1]
    assert_within(samples, LIMITS, DT_S)
    assert target(1.4, 5.0, LIMITS) == -1.0  # a move longer than the room ends at the bound
    with pytest.raises(
        ConfigError, match=r"the joint's position=1\.6 is outside --span -1\.0 1\.5"
    ):
        excitation_plan(1.6, LIMITS, DT_S, 0.3, 2.0)


@pytest.mark.parametrize(
    ("samples", "message"),
    [
        ([0.0, 0.0, 1.6], r"sample 2 = 1\.6 leaves the span"),
        ([-1.2, 0.0], r"sample 0 = -1\.2 leaves the span"),
        ([0.0, float("nan")], r"sample 1 = nan leaves the span"),
        ([0.0, 0.001, 0.0061], r"velocity 0\.51.* exceeds --max-velocity 0\.5"),
        ([0.0, 0.0, 0.00011], r"acceleration 1\.1.* exceeds --max-acceleration 1\.0"),
    ],
)
def test_a_plan_outside_the_limits_is_refused_naming_the_sample(samples, message):
    with pytest.raises(ConfigError, match=message + ": nothing was sent"):
        check_within(np.array(samples), LIMITS, DT_S, "the plan")


def test_a_negative_impulse_shaper_is_caught_by_the_check():
    negative = DiscreteShaper(np.array([2.0, -1.0]), np.array([0, 101]), DT_S)
    with pytest.raises(ConfigError, match="the verification: velocity"):
        verification_plan(0.2, LIMITS, 0.5, {"bad": negative}, VerifyTiming(1.0, 1.0))


@pytest.mark.parametrize(
    ("span", "velocity", "acceleration", "message"),
    [
        ((1.0, -1.0), 1.0, 1.0, r"--span 1\.0 -1\.0 is inverted or empty"),
        ((0.5, 0.5), 1.0, 1.0, r"--span 0\.5 0\.5 is inverted or empty"),
        ((float("nan"), 1.0), 1.0, 1.0, r"--span nan 1\.0: nan is not finite"),
        ((-1.0, math.inf), 1.0, 1.0, r"--span -1\.0 inf: inf is not finite"),
        ((-1.0, 1.0), math.inf, 1.0, r"--max-velocity inf is not finite"),
        ((-1.0, 1.0), 1.0, 0.0, r"--max-acceleration=0\.0"),
        ((-1.0, 1.0), -2.0, 1.0, r"--max-velocity=-2\.0"),
    ],
)
def test_limits_that_are_not_finite_positive_or_ordered_are_refused(
    span, velocity, acceleration, message
):
    with pytest.raises(ConfigError, match=message):
        JointLimits.checked(span, velocity, acceleration)
