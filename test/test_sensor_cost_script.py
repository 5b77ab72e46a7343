"""scripts/sensor_cost.py: the table of what a sensor costs, from a run it makes itself."""

import json
import subprocess
import sys
from pathlib import Path

import yaml

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "sensor_cost.py"
CONFIG = Path(__file__).resolve().parents[1] / "config"


def short_copy(tmp_path, name):
    """config/<name>.yaml with a short trajectory and run (a few thousand steps)."""
    sections = yaml.safe_load((CONFIG / f"{name}.yaml").read_text())
    sections["trajectory"]["ros__parameters"].update(wait_s=2.0, hold_s=1.0)
    sections["plant"]["ros__parameters"]["duration_s"] = 6.0
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(sections))
    return path


def script(*argv):
    return subprocess.run(
        [sys.executable, str(SCRIPT), *argv], capture_output=True, text=True, check=False
    )


def test_the_script_measures_each_scenario_and_writes_its_folder(tmp_path):
    files = [short_copy(tmp_path, n) for n in ("pid_zv_noise", "smc_zvd_noise")]
    done = script(*map(str, files), "--out", str(tmp_path / "runs"), "--json")
    assert done.returncode == 0, done.stderr
    assert "[2/2] smc_zvd_noise" in done.stderr
    data = json.loads(done.stdout)
    pid, smc = data["rows"]
    assert (pid["scenario"], smc["scenario"]) == ("pid_zv_noise", "smc_zvd_noise")
    assert smc["deviation_rms_n"] > 100 * pid["deviation_rms_n"] > 0.0
    assert smc["residual_mm"] < 0.5 * smc["unshaped_residual_mm"]
    folder = Path(data["folder"])
    assert sorted(p.name for p in folder.iterdir()) == [
        "report.md",
        "result.json",
        "sensor_cost.png",
    ]
    report = (folder / "report.md").read_text()
    assert "| effort deviation RMS [N] |" in report and "| smc_zvd_noise |" in report


def test_a_bad_scenario_is_one_line_with_status_2(tmp_path):
    done = script("no_such_scenario", "--out", str(tmp_path))
    assert done.returncode == 2
    assert done.stderr.startswith("error: ") and done.stderr.count("\n") == 1
    assert "'no_such_scenario'" in done.stderr
    assert not any(tmp_path.iterdir())
