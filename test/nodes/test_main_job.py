"""The main job end to end: a scenario over the graph, recorded, analysed, summarised."""

import json

import pytest

from shaped_control.cli import main
from shaped_control.config import resolve_run
from shaped_control.core.metrics import compute_metrics
from shaped_control.core.simulation import simulate


def test_run_writes_a_run_folder_whose_bag_metrics_equal_the_simulator(tmp_path, config_dir, capfd):
    assert main(["run", "smc_unshaped", "smc_zvd", "--out", str(tmp_path)]) == 0
    out = capfd.readouterr()
    (folder,) = tmp_path.iterdir()
    assert folder.name.endswith("-smc_unshaped-smc_zvd")
    for name in ("smc_unshaped", "smc_zvd"):
        sub = folder / name
        assert (sub / f"{name}_bag" / "metadata.yaml").is_file()
        assert (sub / f"{name}_bag" / f"{name}_bag_0.mcap").is_file()
        assert (sub / f"{name}.png").stat().st_size > 20_000
        offline = compute_metrics(simulate(resolve_run([config_dir / f"{name}.yaml"]).scenario).signals())
        recorded = json.loads((sub / "metrics.json").read_text())
        for group, values in offline.to_dict().items():
            for key, value in values.items():
                assert recorded[group][key] == pytest.approx(value, abs=1e-9), (name, group, key)
    summary = (folder / "summary.txt").read_text()
    assert "ROS 2 node graph" in summary
    assert "smc_zvd: residual vibration of m2" in summary and "% less" in summary
    assert "m2 residual vibration |x2-x1| [mm]" in out.out
    assert "[2/2] smc_zvd: running ..." in out.err
    assert (folder / "comparison.png").is_file()
    data = json.loads((folder / "summary.json").read_text())
    assert set(data["scenarios"]) == {"smc_unshaped", "smc_zvd"}


def test_run_refuses_an_unknown_scenario_before_running(tmp_path, capsys):
    assert main(["run", "smc_zvd", "no_such", "--out", str(tmp_path)]) == 2
    assert "error: scenario 'no_such'" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
