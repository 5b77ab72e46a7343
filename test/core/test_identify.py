"""Identification of the hidden mode on the paper's plant, against its closed-loop eigenvalues.

The runs are offline simulations of the commissioning scenarios (equal to the lockstep
graph); the reference values are the modes of the discrete closed loop by core.modes
(plant and controller as implemented, SMC linearised inside its boundary layer at the
target), mapped to continuous time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shaped_control.config import resolve_run
from shaped_control.core.identify import (
    DETECTABILITY_THRESHOLD,
    IdentificationSignals,
    IdentifyError,
    identify,
)
from shaped_control.core.imu import Accelerometer, ImuModel, tool_acceleration
from shaped_control.core.modes import closed_loop_modes
from shaped_control.core.plant import TwoMassParams
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import simulate

CONFIG = Path(__file__).resolve().parents[2] / "config"


def run(scenario_file: str, **plant: float) -> tuple[Scenario, IdentificationSignals]:
    config = resolve_run([CONFIG / f"{scenario_file}.yaml"], values={"plant": plant})
    scenario = config.scenario
    return scenario, IdentificationSignals.of_simulation(simulate(scenario), scenario)


def reference(scenario: Scenario, kind: str) -> tuple[float, float]:
    """(wn, zeta) of the closed loop's mode of ``kind``, by core.modes (discrete loop)."""
    (mode,) = [m for m in closed_loop_modes(scenario) if m.kind == kind]
    return mode.wn_rad_s, mode.zeta


def structural(result):
    (mode,) = result.structural
    return mode


def test_pid_effort_finds_the_hidden_mode_and_the_loops_own():
    scenario, signals = run("commissioning")
    result = identify(signals, use=("effort", "x1"))
    mode = structural(result)
    wn, zeta = reference(scenario, "structural")
    assert abs(mode.wn_rad_s / wn - 1) < 0.01 and abs(mode.zeta / zeta - 1) < 0.15
    assert "effort" in mode.seen_in
    (loop,) = [m for m in result.modes if m.kind == "loop"]
    loop_wn, loop_zeta = reference(scenario, "loop")
    assert abs(loop.wn_rad_s / loop_wn - 1) < 0.01 and abs(loop.zeta / loop_zeta - 1) < 0.15
    assert loop.unexplained < 0.1 < 0.5 < mode.unexplained  # the rule separates them widely


def test_smc_effort_finds_the_hidden_mode_where_x1_is_flat():
    scenario, signals = run("commissioning_smc")
    result = identify(signals, use=("effort", "x1"))
    mode = structural(result)
    wn, zeta = reference(scenario, "structural")
    assert abs(mode.wn_rad_s / wn - 1) < 0.01 and abs(mode.zeta / zeta - 1) < 0.15
    assert mode.unexplained > 0.9  # the stiff loop cancels the push: x1 barely moves
    assert mode.detections["effort"].detectability > mode.detections["x1"].detectability
    assert all(m.kind == "structural" for m in result.modes)  # harmonics are not modes
    assert any("harmonic" in why for _, why in result.rejected)


@pytest.mark.parametrize("scenario_file", ["commissioning", "commissioning_smc"])
def test_sensor_noise_still_within_2_and_25_percent(scenario_file):
    scenario, signals = run(scenario_file, noise_pos_m=1e-5, noise_vel_m_s=1e-3)
    result = identify(signals, use=("effort", "x1"))
    # which of the two happens: the mode is detected (not reported undetectable)
    mode = structural(result)
    assert mode.detections["effort"].detectability >= DETECTABILITY_THRESHOLD
    wn, zeta = reference(scenario, "structural")
    assert abs(mode.wn_rad_s / wn - 1) < 0.02 and abs(mode.zeta / zeta - 1) < 0.25


@pytest.mark.parametrize("scenario_file", ["commissioning", "commissioning_smc"])
def test_no_structural_mode_is_invented(scenario_file):
    # m2 tiny and stiff: its mode is at 1000 rad/s and carries nothing
    _, signals = run(scenario_file, m2_kg=1e-3, k2_n_m=1e3)
    result = identify(signals)
    assert result.structural == []
    assert any(line.startswith("no structural mode detectable") for line in result.statements())
    if scenario_file == "commissioning":  # the PID loop's own mode is still there, as a loop mode
        assert [m.kind for m in result.modes] == ["loop"]


def test_quantised_x1_is_reported_not_detectable_in_x1():
    # SMC pins x1 to microns: a 1 mm encoder cannot see the mode; the effort still does
    _, signals = run("commissioning_smc", resolution_m=1e-3)
    mode = structural(identify(signals, use=("effort", "x1")))
    assert mode.seen_in == ["effort"]
    assert mode.detections["x1"].detectability < DETECTABILITY_THRESHOLD
    assert abs(mode.wn_rad_s / 10.0 - 1) < 0.01


def test_too_short_and_too_quiet_runs_are_refused_with_why():
    config = resolve_run(
        [CONFIG / "commissioning.yaml"],
        values={"trajectory": {"wait_s": 0.4, "hold_s": 0.4}, "plant": {"duration_s": 1.5}},
    )
    short = IdentificationSignals.of_simulation(simulate(config.scenario), config.scenario)
    with pytest.raises(IdentifyError, match=r"too short.*at least 1 s.*lasts 0\.\d+ s"):
        identify(short)
    still = resolve_run([CONFIG / "commissioning.yaml"], values={"trajectory": {"amplitude_m": 0}})
    quiet = IdentificationSignals.of_simulation(simulate(still.scenario), still.scenario)
    with pytest.raises(IdentifyError, match="never moves: nothing excited"):
        identify(quiet)


def test_accelerometer_reads_the_tools_acceleration_with_one_noise_stream():
    scenario, signals = run("commissioning")
    result = simulate(scenario)
    exact = tool_acceleration(scenario.plant, result.state)
    assert np.allclose(signals.imu, exact)  # noise 0 in the scenario
    dv2 = np.diff(result.state[:, 3]) / scenario.dt_s  # the mean acceleration of each step
    assert np.max(np.abs(dv2 - 0.5 * (exact[1:] + exact[:-1]))) < 1e-3 * np.max(np.abs(exact))
    model = ImuModel(imu_enabled=True, imu_noise_m_s2=0.2, seed=7)
    batch = Accelerometer(model, scenario.plant).measure(result.state[:500])
    one = Accelerometer(model, scenario.plant)
    each = np.array([one.measure(row) for row in result.state[:500]])
    assert np.array_equal(batch, each)  # the plant node (one a step) equals offline
    assert 0.15 < np.std(batch - exact[:500]) < 0.25
    assert TwoMassParams().second_mode.wn_rad_s == pytest.approx(10.0)
