import numpy as np
import pytest

from shaped_control.core.errors import ConfigError
from shaped_control.core.metrics import RunSignals, compare_metrics, compute_metrics
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import simulate, simulate_batch


def scenario(controller="pid", shaper="zv", gains=None, **plant):
    return Scenario.from_params(
        {
            "controller": {"ros__parameters": {"type": controller, **(gains or {})}},
            "shaper": {"ros__parameters": {"type": shaper}},
            "plant": {"ros__parameters": plant},
        }
    )


@pytest.mark.parametrize(
    ("controller", "shaper", "least"), [("pid", "zv", 0.65), ("smc", "zvd", 0.9)]
)
def test_the_papers_conclusion_holds(controller, shaper, least):
    """With the paper's shaper the hidden mode's residual vibration drops a lot.

    Measured from the shaper's end (settle 0): PID's own loop mode (6.6 rad/s, zeta
    0.36) still rings there, and no shaper for the hidden mode removes it: 68 %.
    """
    runs = {
        name: simulate(scenario(controller, name)).signals() for name in ("none", shaper)
    }
    measured = compare_metrics(runs)  # one residual window for both
    unshaped, shaped = measured["none"], measured[shaper]
    reduction = 1.0 - shaped.residual.residual_vibration / unshaped.residual.residual_vibration
    assert reduction >= least, f"{controller}+{shaper}: residual vibration only {reduction:.0%} smaller"
    assert shaped.residual.residual_deviation < unshaped.residual.residual_deviation
    for metrics in (unshaped, shaped):
        assert metrics.effort.peak <= 75.0
    # the feedback tracks the measured mass well either way: the shaper is what helps m2
    assert unshaped.m1.max_error < unshaped.m2.max_error


def test_smc_is_robust_over_table_ii():
    """Figs. 10-11: SMC+ZVD with m1 and k1 at the ends of their ranges still tracks."""
    nominal = compute_metrics(simulate(scenario("smc", "zvd")).signals())
    for plant in ({"m1_kg": 2.0}, {"m1_kg": 8.0}, {"k1_n_m": 1.0}, {"k1_n_m": 10.0}):
        varied = compute_metrics(simulate(scenario("smc", "zvd", **plant)).signals())
        assert varied.m1.rms_error == pytest.approx(nominal.m1.rms_error, rel=0.05), plant
        assert varied.residual.residual_vibration < 0.01, plant


def test_batch_equals_single_runs():
    runs = [scenario("smc", "zvd", m1_kg=m1) for m1 in (2.0, 5.0, 8.0)]
    batched = simulate_batch(runs)
    # the batch runs until every plant has settled: each single run is a prefix of it
    for run, result in zip(runs, batched, strict=True):
        single = simulate(run)
        n = len(single.t_s)
        assert len(result.t_s) >= n
        np.testing.assert_allclose(result.state[:n], single.state, atol=1e-12)
        np.testing.assert_allclose(result.effort_n[:n], single.effort_n, atol=1e-9)


def test_batch_of_differing_controllers_equals_single_runs():
    runs = [
        scenario("pid", "zv", {"kp": 150.0, "ki": 100.0}, duration_s=2.0),
        scenario("pid", "zv", {"kd": 40.0, "umax_n": 30.0}, duration_s=2.0),
        scenario("pid", "zv", {"integral_limit_n": 5.0}, umax_n=10.0, duration_s=2.0),
    ]
    batched = simulate_batch(runs)
    for run, result in zip(runs, batched, strict=True):
        single = simulate(run)
        np.testing.assert_allclose(result.state, single.state, rtol=0, atol=1e-12)
        np.testing.assert_allclose(result.effort_n, single.effort_n, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(result.saturated, single.saturated)
    assert np.abs(batched[2].effort_n).max() == 10.0  # the plant's clamp
    assert batched[2].saturated.any() and not batched[0].saturated.any()


def test_batch_of_controllers_with_differing_options_is_refused():
    runs = [scenario("pid"), scenario("pid", gains={"derivative_on": "measurement"})]
    with pytest.raises(ConfigError, match=r"derivative_on=.* differs .* the PID controller"):
        simulate_batch(runs)


def test_the_run_ends_when_the_plant_has_settled():
    s = scenario("pid", "zv")
    result = simulate(s)
    assert len(result.t_s) > s.n_steps  # the PID loop is still moving at the end of the hold
    fixed = Scenario.from_params({"plant": {"ros__parameters": {"duration_s": 2.0}}})
    assert len(simulate(fixed).t_s) == 2000


def test_plant_clamps_at_its_own_limit_and_starts_where_told():
    weak = Scenario.from_params(
        {"plant": {"ros__parameters": {"umax_n": 5.0, "initial_position_m": 0.2, "duration_s": 1.0}}}
    )
    strong = Scenario.from_params(
        {"plant": {"ros__parameters": {"initial_position_m": 0.2, "duration_s": 1.0}}}
    )
    a, b = simulate(weak), simulate(strong)
    assert a.state[0, 0] == a.state[0, 2] == 0.2
    assert not np.allclose(a.state, b.state)  # the controller asks > 5 N: the plant clamps it


def test_lockstep_order_effort_answers_the_state_it_saw():
    result = simulate(scenario(), n_steps=50)
    assert result.t_s[1] == pytest.approx(0.001)
    np.testing.assert_array_equal(result.measured, result.state[:, :2])
    assert np.all(np.abs(result.effort_n) <= 75.0)


def test_batch_mismatch_is_refused():
    with pytest.raises(ConfigError, match="differ in the kind of controller"):
        simulate_batch([scenario("pid"), scenario("smc")])
    with pytest.raises(ConfigError, match="scenarios is empty"):
        simulate_batch([])


def test_metrics_window_is_found_in_the_references():
    result = simulate(scenario("pid", "zv"))
    metrics = compute_metrics(result.signals(), settle_s=0.0)
    start, end = metrics.residual.window_s
    assert start == pytest.approx(1.5 + 0.3146, abs=2e-3)  # arrival + ZV duration
    assert end == pytest.approx(4.5)


def test_metrics_refuse_a_reference_that_never_moves():
    t = np.arange(10) * 0.1
    flat = np.zeros(10)
    with pytest.raises(ConfigError, match="never leaves its start"):
        compute_metrics(RunSignals(t, flat, flat, flat, flat, flat, 75.0))
