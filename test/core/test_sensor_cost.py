"""Sensors that hide the mode: the shaper keeps working, the feedback pays in effort."""

from dataclasses import replace

import pytest

from shaped_control.config import cli_override, resolve_run, scenario_path
from shaped_control.core.sensor_cost import sensor_cost
from shaped_control.core.shapers import design_shaper

SHORT = ["trajectory.wait_s=2.0", "trajectory.hold_s=1.0", "plant.duration_s=6.0"]


def cost_of(name, *extra, shaped=True):
    scenario = resolve_run(
        [scenario_path(name)], [cli_override(text) for text in [*SHORT, *extra]]
    ).scenario
    if not shaped:
        scenario = replace(scenario, shaper=design_shaper("none", 1.0, 0.0))
    return sensor_cost(scenario)


def test_an_ideal_sensor_costs_nothing():
    cost = cost_of("pid_zv")
    assert cost.deviation_rms_n == cost.deviation_peak_n == 0.0
    assert cost.metrics == cost.ideal_metrics


@pytest.mark.parametrize(
    "name", ["pid_zv_noise", "smc_zvd_noise", "pid_zv_resolution", "smc_zvd_resolution"]
)
def test_the_shaper_keeps_cancelling_the_mode_it_never_measures(name):
    shaped, unshaped = cost_of(name), cost_of(name, shaped=False)
    assert shaped.deviation_rms_n > 0.0
    residual = shaped.metrics.residual.residual_vibration
    assert residual == pytest.approx(shaped.ideal_metrics.residual.residual_vibration, rel=0.1)
    assert residual < 0.5 * unshaped.metrics.residual.residual_vibration
    assert shaped.metrics.effort.peak <= 75.0


def test_smc_lambda_1000_amplifies_velocity_noise_into_the_effort():
    pid, smc = cost_of("pid_zv_noise"), cost_of("smc_zvd_noise")
    # SMC: u_bar holds -m1_bar lambda x~' = -5000 N s/m times 1 mm/s of noise: 5 N RMS at least
    assert smc.deviation_rms_n > 4.0
    # PID: kd 28 N s/m times 1 mm/s, kp 238 N/m times 10 um: some 0.03 N
    assert pid.deviation_rms_n < 0.1
    assert smc.deviation_rms_n > 100 * pid.deviation_rms_n
