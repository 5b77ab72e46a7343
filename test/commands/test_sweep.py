"""`shaped-control sweep`: rows equal individual runs, parallel equals serial, bad specs refused."""

import csv
import json
import pickle
import subprocess
import sys

import pytest

from shaped_control.cli import main
from shaped_control.commands.sweep.compute import plan, run_batch
from shaped_control.commands.sweep.figures import mismatch_figure
from shaped_control.commands.sweep.studies import TABLE2_BOX, mismatch, table2
from shaped_control.config import cli_override, resolve_run, scenario_path
from shaped_control.core.formatting import number
from shaped_control.core.metrics import compare_metrics, compute_metrics
from shaped_control.core.shapers import SHAPERS
from shaped_control.core.simulation import simulate
from shaped_control.core.sweep import flat_metrics, grid_rows, parse_axis

#: A short move at 2 ms, 1,750 steps: a 0.5 s ramp, 1.5 s at the target, 3.5 s in all.
QUICK = [
    "-p", "control_period_s=0.002", "-p", "trajectory.ramp_s=0.5", "-p", "trajectory.wait_s=1.5",
    "-p", "trajectory.return_s=0.5", "-p", "plant.duration_s=3.5",
]  # fmt: skip
QUICK_AXES = [QUICK[i + 1] for i in range(0, len(QUICK), 2)]

#: The shaper types of the mismatch study: every one the core has, less none.
SHAPED_TYPES = len(SHAPERS) - 1


def test_a_sweeps_rows_equal_individual_simulate_runs_exactly():
    base = [str(scenario_path("pid_zv"))]
    axes = [parse_axis(s) for s in ("plant.m1_kg=2:8:2", "shaper.type=zv,zvd", *QUICK_AXES)]
    rows = grid_rows(axes)
    records = run_batch(base, rows)  # all four rows and their two twins in one batch
    assert len(records) == 4
    for row, record in zip(rows, records, strict=True):
        alone = simulate(resolve_run(base, [cli_override(t) for t in row]).scenario)
        twin_row = [t for t in row if not t.startswith("shaper.")] + ["shaper.type=none"]
        twin = simulate(resolve_run(base, [cli_override(t) for t in twin_row]).scenario)
        expected = flat_metrics(compute_metrics(alone.signals()))
        assert_same_record(record, expected)
        paired = compare_metrics({"row": alone.signals(), "twin": twin.signals()})
        unshaped = paired["twin"].residual.residual_vibration
        assert record["unshaped_residual_vibration"] == unshaped
        assert record["reduction"] == 1.0 - expected_residual(expected) / unshaped
        assert record["plant.m1_kg"] == float(row[0].partition("=")[2])
    # the zvd rows keep less vibration than the zv rows at the nominal mode
    assert records[1]["reduction"] > records[0]["reduction"] > 0.3


#: The reduced root mean squares are summed in step order, the trace's pairwise: a few
#: ulps apart (see test_simulation); every other column is the trace's, bit for bit.
RMS_TOLERANCE = 1e-12


def assert_same_record(record, expected):
    """``record`` holds the columns of ``expected``: bit for bit, the rms to a few ulps."""
    for name, value in expected.items():
        if ".rms_" in name:
            assert record[name] == pytest.approx(value, rel=RMS_TOLERANCE, abs=0.0), name
        else:
            assert record[name] == value, name  # exact, not approximately


def expected_residual(flat):
    return next(v for k, v in flat.items() if k.endswith("residual_vibration"))


def test_the_worker_is_plain_picklable_and_imports_nothing_heavy():
    assert pickle.loads(pickle.dumps(run_batch)) is run_batch
    code = "import sys, shaped_control.commands.sweep.compute; print(sorted(sys.modules))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = set(eval(done.stdout))  # our own subprocess's list of names
    assert not loaded & {"numpy", "scipy", "matplotlib", "yaml", "shaped_control.config"}


def test_plan_groups_rows_a_batch_can_hold_together():
    base = [str(scenario_path("pid_zv"))]
    rows = grid_rows([parse_axis("controller.type=pid,smc"), parse_axis("plant.m1_kg=2:8:3")])
    batches = plan("arm", base, rows, batch_rows=2)
    kinds = [{r[0] for r in b.rows} for b in batches]
    assert all(len(kind) == 1 for kind in kinds)  # never pid and smc in one batch
    assert sorted(i for b in batches for i in b.index) == list(range(6))
    assert max(len(b.rows) for b in batches) == 2


def _sweep(tmp_path, capsys, *argv):
    code = main(["sweep", *argv, "--out", str(tmp_path), "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def test_parallel_equals_serial_and_the_folder_holds_every_output(tmp_path, capsys):
    argv = ["-p", "plant.k1_n_m=1:10:2", "-p", "shaper.type=zv,mzv", *QUICK, "--batch-rows", "1"]
    serial = _sweep(tmp_path / "serial", capsys, *argv, "-j", "1", "--no-plots")
    parallel = _sweep(tmp_path / "parallel", capsys, *argv, "-j", "2")
    assert serial["arms"]["defaults"]["rows"] == parallel["arms"]["defaults"]["rows"]
    folder = next((tmp_path / "parallel").iterdir())
    assert folder.name.endswith("-sweep-grid")
    with (folder / "rows.csv").open() as stream:
        table = list(csv.DictReader(stream))
    rows = parallel["arms"]["defaults"]["rows"]
    assert len(table) == len(rows) == 4
    assert [float(r["reduction"]) for r in table] == [r["reduction"] for r in rows]
    assert json.loads((folder / "rows.json").read_text())["arms"] == parallel["arms"]
    summary = (folder / "summary.md").read_text()
    worst = parallel["arms"]["defaults"]["worst"]["reduction"]
    assert worst["value"] == min(r["reduction"] for r in rows)
    assert f"| reduction | {number(worst['value'])} |  | {worst['row']} |" in summary
    pngs = sorted(p.name for p in folder.glob("*.png"))
    assert pngs == ["curves_defaults.png"]
    assert (folder / pngs[0]).stat().st_size > 10_000


def test_a_random_sample_shows_progress_and_scatter_plots(tmp_path, capsys):
    code = main(["sweep", "--random", "2", "--seed", "3", "-p", "plant.m1_kg=2:3", *QUICK,
                 "--out", str(tmp_path), "-j", "1"])  # fmt: skip
    out = capsys.readouterr()
    assert code == 0
    assert "sweep: 2/2 rows (100 %)" in out.err and "rows/s" in out.err
    assert "| m1.rms_error |" in out.out
    folder = next(tmp_path.iterdir())
    rows = json.loads((folder / "rows.json").read_text())["arms"]["defaults"]["rows"]
    assert all(2.0 <= r["plant.m1_kg"] < 3.0 for r in rows)
    assert rows[0]["plant.m1_kg"] != rows[1]["plant.m1_kg"]
    assert (folder / "scatter_defaults.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["-p", "plant.m1_kg=2:8:1"], "-p plant.m1_kg=2:8:1: the count '1' must be"),
        (["-p", "plant.m1_kg=2:8:3", "--random", "5"], "leave the count out"),
        (["-p", "plant.m1_kg=2:8:3", "-j", "0"], "--jobs"),
        (["--study", "table2", "--points", "1"], "--points"),
        (["--study", "table2", "-p", "plant.m1_kg=2"], "leave -p and --random out"),
        ([], "nothing to sweep"),
        (["-p", "plant.m1_kg=2", "--seed", "3"], "give --random N too"),
        (["-p", "plant.m1_kg=2", "--name", "a/b"], "one folder name"),
        (["-p", "shaper.type=zv,zvx"], "row 2 of 2 (shaper.type=zvx): shaper.type='zvx' is not"),
    ],
)
def test_bad_sweeps_are_refused_in_one_line(argv, words, tmp_path, capsys):
    code = main(["sweep", *argv, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert words in err
    assert not list(tmp_path.iterdir())  # refused before any folder is made


def test_an_out_under_a_file_is_refused_before_anything_runs(tmp_path, capsys):
    (tmp_path / "FILE").write_text("a file")
    assert main(["sweep", "-p", "plant.m1_kg=2:8:3", "--out", str(tmp_path / "FILE" / "x")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["plant.m1_kgg=2.0", "plant.m1_kg=-1.0", "controller.kp=fast"])
def test_a_sweep_value_gets_the_same_error_as_simulate(value, tmp_path, capsys):
    assert main(["simulate", "-p", value]) == 2
    simulate_error = capsys.readouterr().err.removeprefix("error: ").strip()
    assert main(["sweep", "-p", value, "--out", str(tmp_path)]) == 2
    assert simulate_error in capsys.readouterr().err


def test_a_refusal_from_the_command_line_has_no_traceback(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control", "sweep", "-p", "plant.m1_kg=2:8:x",
         "--out", str(tmp_path)], capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.startswith("error: -p plant.m1_kg=2:8:x: the count 'x'")
    assert "Traceback" not in done.stderr


def test_the_studies_cover_their_boxes():
    smc, pid = table2(2)
    assert (smc.name, pid.name) == ("smc_zvd", "pid_zv")
    assert len(smc.rows) == 8  # the corners of the box
    corners = {tuple(float(t.partition("=")[2]) for t in row) for row in smc.rows}
    assert corners == {(m, k, b) for m in (2.0, 8.0) for k in (1.0, 10.0) for b in (0.5, 1.3)}
    assert list(TABLE2_BOX) == smc.keys
    (arm,) = mismatch(3, None)
    assert len(arm.rows) == 3 * 3 * SHAPED_TYPES  # every type but none, on a 3 x 3 k2 x m2 grid
    k2 = sorted({float(r[0].partition("=")[2]) for r in arm.rows})
    m2 = sorted({float(r[1].partition("=")[2]) for r in arm.rows})
    assert k2 == [5.0, 10.0, 15.0] and m2 == pytest.approx([0.05, 0.1, 0.15])


def test_the_mismatch_study_on_a_short_base(tmp_path, capsys):
    base = tmp_path / "short.yaml"
    text = (scenario_path("pid_zv")).read_text()
    for old, new in [("control_period_s: 0.001", "control_period_s: 0.002"),
                     ("ramp_s: 1.0", "ramp_s: 0.5"), ("wait_s: 3.0", "wait_s: 1.5"),
                     ("return_s: 1.0", "return_s: 0.5"), ("duration_s: 0.0", "duration_s: 3.5")]:  # fmt: skip
        assert old in text
        text = text.replace(old, new)
    base.write_text(text)
    doc = _sweep(tmp_path, capsys, "--study", "mismatch", "--points", "2", "--params-file",
                 str(base), "-j", "1", "--no-plots")  # fmt: skip
    rows = doc["arms"]["mismatch_short"]["rows"]
    assert len(rows) == 2 * 2 * SHAPED_TYPES
    assert {r["shaper.order"] for r in rows} == {3}
    folder = next(p for p in tmp_path.iterdir() if p.name.endswith("-sweep-mismatch"))
    summary = (folder / "summary.md").read_text()
    assert "## Closed loop against the sensitivity curve" in summary
    assert summary.count(" of 4 |") == SHAPED_TYPES  # a line per shaper, 4 plants each
    # far off the design mode the robust shaper leaves less, in theory and in the closed loop
    far = [r for r in rows if abs(r["frequency_ratio"] - 1.0) > 0.3]
    assert far
    for corner in {(r["plant.k2_n_m"], r["plant.m2_kg"]) for r in far}:
        mine = {r["shaper.type"]: r for r in far if (r["plant.k2_n_m"], r["plant.m2_kg"]) == corner}
        assert mine["ei3"]["shaper_v"] < mine["zv"]["shaper_v"]
        assert mine["ei3"]["reduction"] > mine["zv"]["reduction"]
    (arm,) = mismatch(2, str(base))
    figure = mismatch_figure(arm, rows, tmp_path)
    assert figure.name == "mismatch_short_sensitivity.png" and figure.stat().st_size > 30_000
