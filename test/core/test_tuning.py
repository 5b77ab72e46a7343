"""Eq. 7 solved on short trajectories: the limit holds, the cost beats the paper's gains, and
the tuning's own simulation is the simulator's."""

from dataclasses import replace

import numpy as np
import pytest

from shaped_control.config import cli_override, resolve_run, scenario_path
from shaped_control.core.controllers import PIDGains
from shaped_control.core.errors import ConfigError, ShapedControlError
from shaped_control.core.plant import SensorModel, TwoMassParams
from shaped_control.core.simulation import simulate
from shaped_control.core.tuning import (
    TuningModel,
    TuningProblem,
    compare_on_plant,
    reduced_order_matrices,
    tune_pid,
)

PAPER = (238.0, 186.0, 28.0)
#: A short ramp-wait-return at 10 ms: a few hundred steps per candidate run.
SHORT = [
    "control_period_s=0.01",
    "trajectory.start_delay_s=0.2",
    "trajectory.wait_s=1.5",
    "trajectory.hold_s=1.0",
    "controller.type=pid",
]


def short_scenario(*extra):
    overrides = [cli_override(text) for text in [*SHORT, *extra]]
    return resolve_run([scenario_path("pid_zv")], overrides).scenario


def test_reduced_order_model_is_mass_1_alone_eq_6():
    a, b = reduced_order_matrices(TwoMassParams())
    # x1'' = u/m1 - k1/m1 x1 - b1/m1 x1'
    np.testing.assert_allclose(a, [[0.0, 1.0], [-5.5 / 5.0, -0.9 / 5.0]])
    np.testing.assert_allclose(b, [0.0, 1.0 / 5.0])


def test_full_model_cost_and_force_are_the_simulators():
    scenario = short_scenario("shaper.type=none")
    problem = TuningProblem(scenario, TuningModel.FULL)
    done = problem.evaluate(np.array([PAPER, (400.0, 50.0, 40.0)]), record=True)
    for column, (kp, ki, kd) in enumerate([PAPER, (400.0, 50.0, 40.0)]):
        run = simulate(replace(scenario, controller=PIDGains(kp=kp, ki=ki, kd=kd)))
        n = len(problem.t_s)
        error = run.x1[:n] - run.reference[:n, 0]
        assert done.cost[column] == pytest.approx(scenario.dt_s * np.sum(error**2), rel=1e-9)
        assert done.peak_n[column] == pytest.approx(np.max(np.abs(run.effort_n[:n])), rel=1e-9)
        np.testing.assert_allclose(done.x1[:, column], run.x1[:n], rtol=0, atol=1e-12)
        assert not run.saturated.any()  # below the limit: the unbounded run is the real one


@pytest.mark.slow
def test_tuned_gains_meet_the_limit_and_beat_the_papers_gains():
    problem = TuningProblem(short_scenario("shaper.type=none"))
    result = tune_pid(problem, PAPER, starts=2, samples=32, max_iterations=25)

    assert result.peak_n <= problem.umax_n == 75.0
    assert result.cost <= result.baseline_cost
    again = problem.evaluate(np.array([result.gains, PAPER]))  # checked independently
    assert again.peak_n[0] <= 75.0
    assert again.cost[0] == pytest.approx(result.cost, rel=1e-12)
    assert again.cost[1] == pytest.approx(result.baseline_cost, rel=1e-12)
    # on this trajectory the paper's gains leave force unused: the optimum takes it all
    assert result.baseline_peak_n < 60.0
    assert result.limit_active
    assert result.starts[0].start == PAPER
    assert all(len(s.history) >= 2 for s in result.starts)


@pytest.mark.slow
def test_a_tighter_limit_gives_a_feasible_but_costlier_optimum():
    loose = tune_pid(
        TuningProblem(short_scenario("shaper.type=none")),
        PAPER,
        starts=1,
        samples=16,
        max_iterations=25,
    )
    tight_problem = TuningProblem(short_scenario("shaper.type=none", "controller.umax_n=20"))
    tight = tune_pid(tight_problem, PAPER, starts=1, samples=16, max_iterations=25)
    assert tight.peak_n <= 20.0
    assert tight.cost > loose.cost


def test_an_unreachable_limit_is_refused_in_one_sentence():
    problem = TuningProblem(
        short_scenario("shaper.type=none", "controller.umax_n=0.01", "plant.umax_n=0.01")
    )
    with pytest.raises(
        ShapedControlError, match="no PID gains in the search box keep the peak force"
    ):
        tune_pid(problem, PAPER, starts=1, samples=8, max_iterations=5)


def test_an_smc_scenario_is_refused_for_pid_tuning():
    scenario = resolve_run([scenario_path("smc_zvd")]).scenario
    with pytest.raises(ConfigError, match=r"controller\.type is not pid"):
        TuningProblem(scenario)


def test_comparison_runs_each_gain_set_on_the_full_plant_with_an_ideal_sensor():
    scenario = short_scenario("plant.noise_pos_m=1e-3")
    metrics = compare_on_plant(scenario, {"paper": PAPER, "soft": (50.0, 5.0, 10.0)}, 0.0)
    ideal = simulate(replace(scenario, sensor=SensorModel()))
    assert metrics["paper"].effort.peak == pytest.approx(np.max(np.abs(ideal.effort_n)))
    assert metrics["paper"].residual.window_s == metrics["soft"].residual.window_s
    assert metrics["soft"].m1.rms_error > metrics["paper"].m1.rms_error
