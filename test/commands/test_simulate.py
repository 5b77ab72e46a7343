"""`shaped-control simulate`: the metrics of one scenario, its overrides and its limit."""

import json

import pytest

from shaped_control.cli import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_simulate_json_has_the_metric_keys(capsys):
    code, out, _ = run_cli(capsys, "simulate", "--json", "-p", "trajectory.hold_s=1.0")
    assert code == 0
    data = json.loads(out)
    for mass in ("m1", "m2"):
        assert {"rms_error", "max_error"} <= set(data[mass])
    assert data["m2"]["residual_vibration"] > 0.0
    assert {"peak", "saturated_fraction"} <= set(data["effort"])


def test_shared_parameters_need_no_node_and_exponents_are_numbers(capsys):
    code, out, _ = run_cli(
        capsys, "simulate", "--json", "-p", "control_period_s=2e-3", "-p", "shaper.wn_rad_s=1e1"
    )
    assert code == 0
    metrics = json.loads(out)
    assert metrics["m2"]["residual_vibration"] < 0.05  # the ZV at 10 rad/s applies: 0.04
    assert metrics["shaper_delay_s"] == pytest.approx(0.314, abs=3e-3)  # pi / wd, 2 ms grid


def test_plant_limit_counts_in_the_effort_metrics(capsys):
    code, out, _ = run_cli(capsys, "simulate", "--json", "-p", "plant.umax_n=10")
    assert code == 0
    effort = json.loads(out)["effort"]
    assert effort["peak"] == pytest.approx(10.0)
    assert effort["saturated_fraction"] > 0.05
