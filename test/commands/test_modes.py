"""`shaped-control modes`: the table, the report folder, the written params file, the refusals."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from shaped_control.cli import main
from shaped_control.config import resolve_run

ROOT = Path(__file__).resolve().parents[2]
PNG = b"\x89PNG\r\n\x1a\n"


@dataclass
class Done:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def modes(capsys, monkeypatch, tmp_path):
    """Run ``shaped-control modes ARGS`` in this process, from ``tmp_path``."""
    monkeypatch.chdir(tmp_path)

    def run(*args: str) -> Done:
        try:
            code = main(["modes", *args])
        except SystemExit as exit_:  # --help
            code = int(exit_.code or 0)
        out = capsys.readouterr()
        return Done(code, out.out, out.err)

    return run


def only_folder(parent: Path) -> Path:
    [folder] = [p for p in parent.iterdir() if p.is_dir()]
    return folder


@pytest.mark.ros
def test_pid_table_report_and_written_multi_mode_file(modes, tmp_path):
    from shaped_control.nodes.spin import check_ros_arguments

    written = tmp_path / "pid_closed_loop.yaml"
    done = modes(
        "--params-file", str(ROOT / "config" / "pid_zv.yaml"), "--out", str(tmp_path / "runs"),
        "--write", str(written), "--modes", "closed-loop",
    )  # fmt: skip

    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    assert "simulating 4 shapers" in done.stderr  # progress
    lines = done.stdout.splitlines()
    loop = next(line.split() for line in lines if line.startswith("loop "))
    assert float(loop[1]) == pytest.approx(6.62, abs=0.01)  # wn
    assert float(loop[2]) == pytest.approx(0.358, abs=0.001)  # zeta
    assert any(line.startswith("structural ") for line in lines)
    assert any(line.startswith("real ") for line in lines)
    assert any(line.startswith("multi_mode against zv:") for line in lines)
    assert any(line.startswith("Not removed by any shaper: the real pole") for line in lines)

    folder = only_folder(tmp_path / "runs")
    for figure in ("poles.png", "responses.png"):
        assert (folder / figure).read_bytes().startswith(PNG)
    report = (folder / "report.md").read_text()
    assert "## What it buys" in report and "![responses.png](responses.png)" in report
    result = json.loads((folder / "modes.json").read_text())
    kinds = [mode["kind"] for mode in result["closed_loop"]]
    assert kinds == ["structural", "loop", "real"]
    comparison = result["comparison"]
    deflection = {name: m["m2"]["residual_vibration"] for name, m in comparison.items()}
    assert deflection["multi_mode"] < 0.2 * deflection["zv"]
    windows = {tuple(m["m2"]["window_s"]) for m in comparison.values()}
    assert len(windows) == 1  # one shared window
    assert result["written"] == str(written)

    # the written file: a complete scenario the core and rcl both read, with the design
    shaper = resolve_run([written]).values["shaper"]
    assert shaper["extra_modes_wn_rad_s"] == tuple(
        result["designs"]["multi_mode"]["extra_modes_wn_rad_s"]
    )
    assert shaper["wn_rad_s"] == result["designs"]["multi_mode"]["wn_rad_s"]
    check_ros_arguments(["graph", "--ros-args", "--params-file", str(written)])
    # it is the package's pid_multimode.yaml, to the digit
    package = resolve_run([ROOT / "config" / "pid_multimode.yaml"]).values
    assert resolve_run([written]).values == package


def test_smc_json_has_no_loop_pair_so_no_multi_mode_design(modes, tmp_path):
    done = modes(
        "--params-file", "smc_zvd", "--type", "zvd", "--json", "--out", str(tmp_path),
        "-p", "plant.duration_s=5.0",  # the wait ends at 4.5 s; no settling tail
    )  # fmt: skip

    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert [mode["kind"] for mode in result["closed_loop"]] == ["structural", "real", "real"]
    assert list(result["designs"]) == ["unshaped", "zvd", "zvd_closed_loop"]
    assert any("no complex pole pair" in note for note in result["notes"])
    assert any("boundary layer" in note for note in result["notes"])
    assert result["written"] is None
    assert (Path(result["run_folder"]) / "report.md").is_file()


def test_help_explains_the_model_and_the_options(modes):
    done = modes("--help")

    assert done.returncode == 0
    text = " ".join(done.stdout.split())
    for words in ("exact discrete-time loop", "boundary layer", "--write", "--modes", "--json"):
        assert words in text


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--write", "x.yaml"], "error: --write needs --modes closed-loop"),
        (["--modes", "closed-loop"], "error: --modes says what --write designs"),
        (["--write", "x.txt", "--modes", "structural"], "expected a .yaml file"),
        (["--write", "no/such/x.yaml", "--modes", "structural"], "does not exist"),
        (["--type", "fast"], "error: argument --type: invalid choice: 'fast'"),
        (
            ["--params-file", "smc_zvd", "-p", "controller.smc_switching=sign"],
            "error: controller.smc_switching=sign is not linear anywhere",
        ),
        (
            ["-p", "shaper.extra_modes_zeta=[0.3]"],
            "error: shaper.extra_modes_wn_rad_s has 0 values and shaper.extra_modes_zeta has 1",
        ),
        (["--settle-s", "-1"], "error: settle_s=-1.0 is out of range"),
        (
            ["-p", "shaper.extra_modes_wn_rad_s=[0.001]", "-p", "shaper.extra_modes_zeta=[0.1]"],
            "and extra_modes_wn_rad_s=[0.001] lasts 3158 s",
        ),
    ],
    ids=["write_without_modes", "modes_without_write", "not_yaml", "no_folder", "bad_type",
         "sign_switching", "mismatched_lengths", "negative_settle", "extra_mode_too_long"],
)  # fmt: skip
def test_bad_input_is_one_line_and_status_2(modes, tmp_path, args, message):
    done = modes(*args, "--out", str(tmp_path / "runs"))

    assert done.returncode == 2
    assert message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not (tmp_path / "runs").exists()  # nothing written


def test_the_real_process_refuses_in_one_line_too(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control", "modes", "--write", "x.yaml"],
        capture_output=True, text=True, timeout=60, cwd=tmp_path, check=False,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr == "error: --write needs --modes closed-loop (or --modes structural)\n"
