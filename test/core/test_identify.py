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
    MassModel,
    identify,
    quiet_segments,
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
    assert all(h.of is mode for h in result.harmonics)
    every = identify(signals)  # with the accelerometer: the 2nd and 4th harmonics stand out
    assert {h.multiple for h in every.harmonics} >= {2}
    assert all(h.of.kind == "structural" for h in every.harmonics)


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


def test_quantised_noisy_smc_searches_the_band_it_reports_and_names_the_waits_left_out():
    # 1 mm counts and noise: the SMC bangs to its limit now and then in the waits, which
    # cuts them; the band is what the longest quiet segment resolves, and says so
    _, signals = run("smc_zvd_resolution", noise_pos_m=1e-5, noise_vel_m_s=1e-3, seed=1)
    result = identify(signals)
    longest = max(b - a for a, b in result.segments_s)
    low, high = result.band_rad_s
    assert low == pytest.approx(4 * np.pi / longest, rel=1e-2) and low < 10.0 < high
    used = quiet_segments(signals)
    still = np.abs(np.diff(signals.shaped_pos, prepend=np.nan)) == 0  # 0 m moves: a wait
    named = [line for line in result.notes if line.startswith("wait ")]
    assert named and all("at the limit (75 N)" in line and " % of its samples" in line
                         for line in named)  # fmt: skip
    for line in named:  # each named wait really lost at least 5 % of its samples
        start, stop = (float(v) for v in line.split("t = ")[1].split(" s)")[0].split("-"))
        inside = (signals.t_s >= start) & (signals.t_s <= stop) & still
        kept = sum(int(np.sum(inside[s])) for s in used)
        assert kept <= 0.95 * np.sum(inside)
    statements = result.statements()
    assert statements[: len(result.notes)] == result.notes
    if not result.structural:
        assert f"between {low:.2f} and {high:.1f} rad/s" in statements[-1]


MASS = MassModel(5.0, 5.5, 0.9)


def free_response(modes: list[tuple[float, float, float, bool]], seed: int = 0):
    """A run's effort and x1: one move, then free ringing of ``modes`` and white noise.

    Each mode (wn, zeta, effort amplitude, loop): a loop mode moves x1 as mass 1's own
    model says (X = U / Z(s)); a structural one leaves x1 still.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 8.0, 0.001)
    after = np.maximum(t - 0.5, 0.0)
    effort, x1 = 1e-3 * rng.standard_normal(t.size), 1e-7 * rng.standard_normal(t.size)
    for wn, zeta, amplitude, loop in modes:
        pole = complex(-zeta * wn, wn * np.sqrt(1 - zeta**2))
        ringing = amplitude * np.exp(pole * after)
        effort += ringing.real
        x1 += (ringing / MASS.impedance(pole)).real if loop else 0.0
    return IdentificationSignals(t, np.minimum(t, 0.5), effort, x1, 1e9, MASS)


def test_a_harmonic_stronger_than_its_mode_is_reported_as_a_harmonic_not_a_loop_mode():
    # the SMC's switching terms put 4 x the 7.06 rad/s ringing into the effort, stronger
    # than the mode itself, and it moves x1 as a loop mode would
    result = identify(free_response([(7.06, 0.07, 1.0, False), (28.25, 0.087, 3.0, True)]))
    (mode,) = result.modes
    assert mode.kind == "structural" and abs(mode.wn_rad_s / 7.06 - 1) < 1e-3
    (harmonic,) = result.harmonics
    assert harmonic.multiple == 4 and harmonic.of is mode
    assert abs(harmonic.wn_rad_s / 28.25 - 1) < 1e-3
    assert any(line.startswith("harmonic at 28.2") for line in result.statements())
    assert result.to_dict()["harmonics"][0]["multiple"] == 4


def test_a_weak_mode_in_the_band_is_said_when_dropped():
    result = identify(free_response([(10.0, 0.05, 3e-4, False)]), use=("effort",))
    assert result.modes == []
    wn, score, _ = max(result.dropped, key=lambda d: d[1])
    assert abs(wn / 10.0 - 1) < 0.02 and score >= DETECTABILITY_THRESHOLD / 3
    assert any(line.startswith(f"strongest pair fitted in the band and dropped: {wn:.3f}")
               for line in result.statements())  # fmt: skip


def test_frequencies_above_30_rad_s_are_not_clipped():
    result = identify(free_response([(45.0, 0.03, 0.01, False)]), use=("effort",))
    (mode,) = result.modes
    assert abs(mode.wn_rad_s / 45.0 - 1) < 1e-3
