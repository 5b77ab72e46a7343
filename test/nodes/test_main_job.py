"""The main job end to end: a scenario over the graph, recorded, analysed, summarised."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from node_helpers import WAIT_S

from shaped_control.cli import main
from shaped_control.config import resolve_run
from shaped_control.core.metrics import compare_metrics
from shaped_control.core.simulation import simulate

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def flat(tree, prefix=""):
    """A nested JSON dict as {dotted.key: number}."""
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(flat(value, f"{prefix}{key}."))
        else:
            for i, number in enumerate(value if isinstance(value, list) else [value]):
                out[f"{prefix}{key}[{i}]"] = number
    return out


def test_run_writes_a_run_folder_whose_bag_metrics_equal_the_simulator(tmp_path, config_dir, capfd):
    assert main(["run", "smc_unshaped", "smc_zvd", "--out", str(tmp_path)]) == 0
    out = capfd.readouterr()
    (folder,) = tmp_path.iterdir()
    assert folder.name.endswith("-smc_unshaped-smc_zvd")
    names = ("smc_unshaped", "smc_zvd")
    offline = compare_metrics({
        name: simulate(resolve_run([config_dir / f"{name}.yaml"]).scenario).signals() for name in names
    })  # fmt: skip
    for name in names:
        sub = folder / name
        assert (sub / f"{name}_bag" / "metadata.yaml").is_file()
        assert (sub / f"{name}_bag" / f"{name}_bag_0.mcap").is_file()
        assert (sub / f"{name}.png").stat().st_size > 20_000
        recorded = json.loads((sub / "metrics.json").read_text())
        expected = offline[name].to_dict()
        assert recorded["m2"]["window_s"] == expected["m2"]["window_s"]  # shared: ZVD's end
        assert recorded["effort"]["peak_command"] > 3000.0  # SMC's corners, before the clamp
        assert flat(recorded) == pytest.approx(flat(expected), abs=1e-9), name
    summary = (folder / "summary.txt").read_text()
    assert "ROS 2 node graph" in summary
    assert "smc_zvd: residual vibration of m2" in summary and "% less" in summary
    assert "m2 residual deflection |x2-x1| [mm]" in out.out
    assert "[2/2] smc_zvd: running ..." in out.err
    assert (folder / "comparison.png").is_file()
    data = json.loads((folder / "summary.json").read_text())
    assert set(data["scenarios"]) == {"smc_unshaped", "smc_zvd"}


def test_run_refuses_an_unknown_scenario_before_running(tmp_path, capsys):
    assert main(["run", "smc_zvd", "no_such", "--out", str(tmp_path)]) == 2
    assert "error: scenario 'no_such'" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def _write(path, text):
    path.write_text(text)
    return str(path)


def test_run_checks_every_scenario_with_rcl_before_running_any(tmp_path, capfd):
    # PyYAML reads this list; rcl (and so the params-file reader) refuses a mixed list
    mixed = _write(
        tmp_path / "mixed.yaml",
        "controller:\n  ros__parameters:\n    type: smc\n    smc_m1_bounds_kg: [2, 8.0]\n",
    )
    assert main(["run", "pid_zv", mixed, "--out", str(tmp_path / "runs")]) == 2
    err = capfd.readouterr().err
    assert err.startswith("error: params file ") and "mixed.yaml" in err and err.count("\n") == 1
    assert not (tmp_path / "runs").exists()


def test_run_refuses_a_scenario_it_cannot_measure_before_running_any(tmp_path, capsys):
    short_wait = _write(
        tmp_path / "short_wait.yaml", "trajectory:\n  ros__parameters:\n    wait_s: 0.1\n"
    )
    assert main(["run", "--offline", "pid_zv", short_wait, "--out", str(tmp_path / "runs")]) == 2
    warning, error = capsys.readouterr().err.splitlines()
    assert warning.startswith("warning: the zv shaper lasts 0.315 s, longer than the wait")
    assert error.startswith(
        "error: scenario short_wait: the shaped reference never reaches the target"
    )
    assert not (tmp_path / "runs").exists()


def test_the_same_scenario_twice_is_run_twice(tmp_path, capsys):
    assert main(["run", "--offline", "pid_zv", "pid_zv", "--json", "--out", str(tmp_path)]) == 0
    assert set(json.loads(capsys.readouterr().out)) == {"pid_zv", "pid_zv-2"}
    (folder,) = tmp_path.iterdir()
    assert (folder / "pid_zv-2" / "metrics.json").is_file() and (
        folder / "pid_zv" / "pid_zv.png"
    ).is_file()


def test_a_run_that_fails_keeps_what_finished_and_says_so(tmp_path, capsys, monkeypatch):
    import shaped_control.commands.run.compute as main_job

    real_plot = main_job.plot_run

    def plot_run(signals, title, path, *window):
        if title.startswith("smc_zvd:"):
            raise OSError(28, "No space left on device", str(path))
        return real_plot(signals, title, path, *window)

    monkeypatch.setattr(main_job, "plot_run", plot_run)
    assert main(["run", "--offline", "pid_zv", "smc_zvd", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.rstrip().endswith("No space left on device")
    (folder,) = tmp_path.iterdir()
    assert sorted(p.name for p in folder.iterdir()) == ["INCOMPLETE.txt", "pid_zv"]
    assert (
        "stopped during smc_zvd: [Errno 28] No space left on device"
        in (folder / "INCOMPLETE.txt").read_text()
    )
    assert main(["run", "--offline", "smc_zvd", "--out", str(tmp_path / "alone")]) == 2
    assert "removed " in capsys.readouterr().err and not any((tmp_path / "alone").iterdir())


def test_ctrl_c_during_a_graph_run_leaves_no_partial_folder(tmp_path):
    process = subprocess.Popen(
        [sys.executable, "-m", "shaped_control", "run", "pid_zv", "--out", str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])},
    )  # fmt: skip
    deadline = time.monotonic() + WAIT_S
    while not any(tmp_path.glob("*/pid_zv/pid_zv_bag/*.mcap")):  # the graph is recording
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=WAIT_S)
    assert process.returncode == 130 and "Traceback" not in err
    assert err.rstrip().endswith("no scenario finished\ninterrupted")
    assert not any(tmp_path.iterdir())
