import json
import subprocess
import sys

import pytest

from shaped_control.cli import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_shaper_json_gives_the_papers_zv(capsys):
    code, out, _ = run_cli(capsys, "shaper", "ZV", "--wn", "10", "--zeta", "0.05", "--json")
    assert code == 0
    data = json.loads(out)
    assert [round(a, 4) for a in data["amplitudes"]] == [0.5392, 0.4608]
    assert [round(t, 4) for t in data["times"]] == [0.0, 0.3146]


def test_shaper_table_and_discrete(capsys):
    code, out, _ = run_cli(capsys, "shaper", "zvd", "--wn", "10", "--zeta", "0.05", "--dt", "0.001")
    assert code == 0
    assert "0.6291" in out
    assert "insensitivity" in out
    assert "at dt = 0.001 s" in out


def test_simulate_json_has_the_metric_keys(capsys):
    code, out, _ = run_cli(capsys, "simulate", "--json", "-p", "trajectory.hold_s=1.0")
    assert code == 0
    data = json.loads(out)
    for mass in ("m1", "m2"):
        assert {"rms_error", "max_error"} <= set(data[mass])
    assert data["m2"]["residual_vibration"] > 0.0
    assert {"peak", "saturated_fraction"} <= set(data["effort"])


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["shaper", "zv", "--wn", "-1", "--zeta", "0.05"], "error: wn_rad_s=-1.0 is out of range"),
        (["shaper", "zz", "--wn", "10", "--zeta", "0.05"], "error: "),
        (["simulate", "-p", "controller.kp=fast"], "error: controller.kp='fast' is not a number"),
        (["simulate", "-p", "kp=3"], "error: -p 'kp=3' is not of the form node.name=value"),
        (["simulate", "--params-file", "no_such_scenario"], "error: scenario 'no_such_scenario'"),
    ],
)
def test_bad_input_is_one_line_error_not_a_traceback(capsys, argv, message):
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert err.startswith(message)
    assert "Traceback" not in err


def test_python_dash_m_and_help():
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control", "--help"], capture_output=True, text=True, check=True
    )
    for command in ("run", "simulate", "shaper", "analyze", "replay", "params"):
        assert command in done.stdout


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--settle-s", "-1"], "error: settle_s=-1.0 is out of range"),
        (["simulate", "-p", "plant.mode=realtime"], "error: mode differs between nodes"),
        (["shaper", "zv", "--wn", "10", "--zeta", "0.05", "--band-tolerance", "2"], "error: --band-tolerance=2.0 is out of range"),
    ],
)
def test_more_bad_input(capsys, argv, message):
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert err.startswith(message)


def test_shared_parameters_need_no_node_and_exponents_are_numbers(capsys):
    code, out, _ = run_cli(capsys, "simulate", "--json", "-p", "control_period_s=2e-3", "-p", "shaper.wn_rad_s=1e1")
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


def test_shaper_options_that_do_not_apply_are_noted_and_ei_band_uses_its_tolerance(capsys):
    code, out, err = run_cli(capsys, "shaper", "zv", "--wn", "10", "--zeta", "0.05", "--order", "3")
    assert code == 0
    assert "note: --order applies to zvdn only" in err
    code, out, _ = run_cli(capsys, "shaper", "ei", "--wn", "10", "--zeta", "0.05", "--tolerance", "0.1")
    assert "insensitivity at V <= 10%" in out
    assert "width 0.000" not in out
    code, out, _ = run_cli(capsys, "shaper", "zvdn", "--wn", "10", "--zeta", "0.05", "--json")
    assert len(json.loads(out)["amplitudes"]) == 4  # order 2 by default (ZVDD), as the node parameter
