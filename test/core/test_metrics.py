"""The metrics that compare runs: one window, one duration, the command before the clamp."""

import itertools
from dataclasses import replace

import numpy as np
import pytest

from shaped_control.core.errors import ConfigError
from shaped_control.core.metrics import (
    compare_metrics,
    compute_metrics,
    median_steps,
    shared_window,
)
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import simulate


def scenario(controller: str, shaper: str) -> Scenario:
    return Scenario.from_params(
        {
            "controller": {"ros__parameters": {"type": controller}},
            "shaper": {"ros__parameters": {"type": shaper}},
        }
    )


@pytest.fixture(scope="module")
def runs():
    cases = {"pid_none": ("pid", "none"), "pid_zv": ("pid", "zv"), "pid_zvd": ("pid", "zvd")}
    return {name: simulate(scenario(*case)).signals() for name, case in cases.items()}


def test_the_shared_window_is_the_same_whatever_the_order(runs):
    reference = compare_metrics(runs)
    for order in itertools.permutations(runs):
        again = compare_metrics({name: runs[name] for name in order})
        assert again == reference
    windows = {m.residual.window_s for m in reference.values()}
    assert len(windows) == 1
    ((opens, closes),) = windows
    # it opens when the longest shaper (ZVD, 0.63 s after the arrival at 1.5 s) has finished
    assert opens == pytest.approx(1.5 + 0.630, abs=2e-3)
    assert closes == pytest.approx(4.5)


def test_an_unshaped_run_alone_is_measured_earlier_than_in_the_comparison(runs):
    alone = compute_metrics(runs["pid_none"])
    compared = compare_metrics(runs)["pid_none"]
    assert alone.residual.window_s[0] == pytest.approx(1.5, abs=2e-3)
    # measured earlier, its vibration is larger: the flattering effect of a window per run
    assert alone.residual.residual_vibration >= compared.residual.residual_vibration


def test_settle_time_moves_the_shared_window(runs):
    later = shared_window(list(runs.values()), settle_s=0.5)
    assert later.residual_s[0] == pytest.approx(
        shared_window(list(runs.values())).residual_s[0] + 0.5
    )
    with pytest.raises(ConfigError, match="settle_s"):
        shared_window(list(runs.values()), settle_s=-1.0)
    with pytest.raises(ConfigError, match="the residual window is empty"):
        shared_window(list(runs.values()), settle_s=10.0)


def test_errors_cover_the_common_duration_and_both_references(runs):
    metrics = compare_metrics(runs)
    shortest = min(float(s.t_s[-1]) for s in runs.values())
    for name, m in metrics.items():
        assert m.duration_s == (0.0, shortest)
        signals = runs[name]
        inside = signals.t_s <= shortest
        error = signals.x1[inside] - signals.shaped_pos[inside]
        assert m.m1.max_error_shaped == pytest.approx(np.max(np.abs(error)), rel=1e-12)
    # the shaper delays the move: worse against the raw reference, better against its own
    shaped, unshaped = metrics["pid_zvd"], metrics["pid_none"]
    assert shaped.m1.rms_error > unshaped.m1.rms_error
    assert shaped.m1.rms_error_shaped < shaped.m1.rms_error
    assert unshaped.m1.rms_error_shaped == unshaped.m1.rms_error  # no shaper: the same reference


def test_shaper_delay_is_its_duration_on_the_grid(runs):
    metrics = compare_metrics(runs)
    assert metrics["pid_none"].shaper_delay_s == 0.0
    assert metrics["pid_zv"].shaper_delay_s == pytest.approx(0.315, abs=1e-3)
    assert metrics["pid_zvd"].shaper_delay_s == pytest.approx(0.630, abs=1e-3)


def test_saturation_in_ms_and_the_command_before_the_clamp():
    smc = simulate(scenario("smc", "none"))
    metrics = compute_metrics(smc.signals())
    clamped = np.abs(smc.effort_n) >= 75.0 * (1 - 1e-12)
    assert metrics.effort.saturated_ms == pytest.approx(1e3 * 1e-3 * clamped.sum())
    assert metrics.effort.saturated_fraction == pytest.approx(clamped.mean())
    assert metrics.effort.peak == pytest.approx(75.0)
    # the paper's lambda = 1000 asks for thousands of newtons at the corners
    assert metrics.effort.peak_command == pytest.approx(np.max(np.abs(smc.command_n)))
    assert metrics.effort.peak_command > 1000.0
    unknown = compute_metrics(replace(smc.signals(), command_n=None))
    assert unknown.effort.peak_command is None
    assert unknown.to_dict()["effort"]["peak_command"] is None


def test_the_command_equals_the_effort_where_nothing_clamps():
    pid = simulate(scenario("pid", "zv"))
    np.testing.assert_array_equal(pid.command_n, pid.effort_n)


@pytest.mark.parametrize("period_ns", [1_000_000, 333_333, 100_000])
def test_median_steps_of_many_prefixes_are_numpys_medians(period_ns):
    t_s = np.arange(40_000, dtype=np.int64) * period_ns / 1e9
    ends = np.concatenate([np.random.default_rng(7).integers(2, 40_001, 500), [2, 3, 40_000]])
    expected = [np.median(np.diff(t_s[:end])) for end in ends]
    assert np.array_equal(median_steps(t_s, ends), expected)
