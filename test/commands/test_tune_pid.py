"""`shaped-control tune-pid` end to end: a short trajectory tuned against its ZV-shaped reference."""

import json
import subprocess
import sys

import pytest

from shaped_control.cli import main
from shaped_control.config import resolve_run
from shaped_control.core.metrics import compute_metrics
from shaped_control.core.simulation import simulate

pytestmark = pytest.mark.slow  # seconds: a tuning run

SHORT = [
    "-p", "control_period_s=0.01", "-p", "trajectory.start_delay_s=0.2",
    "-p", "trajectory.wait_s=1.5", "-p", "trajectory.hold_s=1.0",
]  # fmt: skip


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """One run of the command, --shaped zv, as a user would start it: its JSON and folder."""
    out = tmp_path_factory.mktemp("runs")
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control", "tune-pid", *SHORT, "--shaped", "zv",
         "--starts", "2", "--samples", "16", "--max-iterations", "15", "--out", str(out),
         "--json"],
        check=False, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "global stage" in done.stderr and "start 2/2" in done.stderr  # progress
    data = json.loads(done.stdout)
    (folder,) = out.iterdir()
    return data, folder


def test_the_run_folder_holds_report_params_figure_and_json(tuned):
    data, folder = tuned
    assert folder.name.endswith("-tune-pid-zv")
    assert sorted(p.name for p in folder.iterdir()) == [
        "report.md", "result.json", "tune_pid.png", "tuned.yaml",
    ]  # fmt: skip
    assert json.loads((folder / "result.json").read_text()) == data
    assert (folder / "tune_pid.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (folder / "report.md").read_text()
    assert "eq. 7" in report and "the reference shaped by zv" in report


def test_tuned_gains_meet_the_force_limit_and_cost_no_more_than_the_papers(tuned):
    data, _ = tuned
    assert data["baseline"]["gains"] == {"kp": 238.0, "ki": 186.0, "kd": 28.0}
    assert data["peak_n"] <= data["umax_n"] == 75.0
    assert data["cost_m2_s"] <= data["baseline"]["cost_m2_s"]
    assert data["reference"] == "shaped by zv"


def test_tuning_against_the_shaped_reference_lowers_the_residual_with_its_shaper(tuned):
    data, _ = tuned
    runs = data["comparison"]["runs"]
    assert data["comparison"]["shaper"] == "zv"
    assert runs["tuned"]["m2"]["residual_vibration"] < runs["baseline"]["m2"]["residual_vibration"]
    assert runs["tuned"]["effort"]["peak"] <= 75.0


def test_the_params_file_sets_the_gains_and_runs_as_tuned(tuned):
    data, folder = tuned
    run = resolve_run([folder / "tuned.yaml"])
    controller = run.values["controller"]
    assert controller["type"] == "pid"
    assert {k: controller[k] for k in ("kp", "ki", "kd")} == data["gains"]
    assert run.values["shaper"]["type"] == "zv"
    assert run.values["trajectory"]["wait_s"] == 1.5  # the trajectory it was tuned on
    # the file runs what the comparison ran as "tuned" (the same scenario, the same gains)
    metrics = compute_metrics(simulate(run.scenario).signals())
    tuned_run = data["comparison"]["runs"]["tuned"]
    assert metrics.residual.residual_vibration == pytest.approx(
        tuned_run["m2"]["residual_vibration"], rel=1e-12
    )
    assert metrics.effort.peak == pytest.approx(tuned_run["effort"]["peak"], rel=1e-12)


@pytest.mark.ros
def test_rcl_reads_the_params_file_as_the_graph_will(tuned):
    from shaped_control.nodes.spin import check_ros_arguments

    _, folder = tuned
    check_ros_arguments(["graph", "--ros-args", "--params-file", str(folder / "tuned.yaml")])
    assert "read back by the parameter table and by rcl" in (folder / "report.md").read_text()


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["--shaped", "zz"], "shaper.type='zz'"),
        (["--starts", "0"], "--starts 0"),
        (["--max-iterations", "0"], "--max-iterations 0"),
        (["--plant", "half"], "--plant"),
        (["--settle-s", "-1"], "--settle-s=-1"),
        (["--params-file", "no_such_scenario"], "'no_such_scenario'"),
        (["-p", "controller.kp=fast"], "controller.kp='fast'"),
    ],
)
def test_bad_input_is_one_line_naming_it_with_status_2(capsys, tmp_path, argv, names):
    code = main(["tune-pid", *argv, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1 and names in err, err
    assert not any(tmp_path.iterdir())


def test_help_explains_the_problem(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["tune-pid", "--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert "(x1 - xd)^2" in out and "--shaped" in out and "--plant" in out
