"""`shaped-control paper`: the matrix run offline, its report checked against the runs.

The whole matrix is simulated once for the module (about 15 s of CPU); the command then
runs on those very runs, so that the test can compute compare_metrics of them itself and
hold the report to it. Every verdict must follow the numbers: altered metrics flip it,
and no verdict is written into the claims.
"""

import ast
import contextlib
import io
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import shaped_control.commands.paper.command as paper_command
import shaped_control.commands.paper.compute as paper
from shaped_control.cli import main
from shaped_control.commands.paper.claims import CLAIMS, Reading, Verdict, check, verdict_of
from shaped_control.config import resolve_run
from shaped_control.core.metrics import compare_metrics
from shaped_control.core.simulation import simulate

CLAIMS_SOURCE = Path(paper.__file__).with_name("claims.py")


@pytest.fixture(scope="module")
def matrix():
    runs = paper.plan(list(paper.GROUPS))
    return runs, paper.simulate_all(runs, progress=False)


@pytest.fixture(scope="module")
def report(matrix, tmp_path_factory):
    """The command's run folder, made from the module's simulated runs."""
    _, outcomes = matrix
    out = tmp_path_factory.mktemp("paper")
    stdout, stderr = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(
            paper_command,
            "simulate_all",
            lambda planned, progress=True: {r.case.name: outcomes[r.case.name] for r in planned},
        )
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            assert main(["paper", "--offline", "--out", str(out)]) == 0
    (folder,) = out.iterdir()
    data = json.loads((folder / "report.json").read_text())
    return folder, data, stdout.getvalue(), stderr.getvalue()


def _groups(outcomes):
    signals = {name: outcome.signals for name, outcome in outcomes.items()}
    return {g: compare_metrics({n: signals[n] for n in names}) for g, names in paper.GROUPS.items()}


def test_the_matrix_is_the_issues(matrix):
    runs, outcomes = matrix
    by_name = {run.case.name: run for run in runs}
    for controller in ("pid", "smc"):
        for shaper in ("none", "zv", "zvd"):
            name = f"{controller}_{'unshaped' if shaper == 'none' else shaper}"
            assert by_name[name].config.values["shaper"]["type"] == shaper
            assert by_name[name].config.values["controller"]["type"] == controller
    plants = {name: by_name[name].config.values["plant"] for name in paper.GROUPS["table2"][2:]}
    assert sorted(p["m1_kg"] for p in plants.values()) == [2.0, 5.0, 5.0, 5.0, 5.0, 8.0]
    assert sorted(p["k1_n_m"] for p in plants.values()) == [1.0, 5.5, 5.5, 5.5, 5.5, 10.0]
    assert sorted(p["b1_n_s_m"] for p in plants.values()) == [0.5, 0.9, 0.9, 0.9, 0.9, 1.3]
    lambdas = sorted(by_name[name].smc_lambda for name in paper.GROUPS["lambda"])
    assert lambdas[0] <= 10.0 and lambdas[-1] >= 3000.0 and 1000.0 in lambdas
    assert {by_name[name].config.values["shaper"]["type"] for name in paper.GROUPS["lambda"]} == {
        "none"
    }
    # a run of the matrix is the simulator's run of its file and values
    lam = by_name["smc_lambda_30"]
    alone = simulate(resolve_run([lam.path], values={"controller": {"smc_lambda": 30.0}}).scenario)
    np.testing.assert_array_equal(alone.x2, outcomes["smc_lambda_30"].signals.x2)


def test_report_numbers_are_compare_metrics_of_the_runs(matrix, report):
    runs, outcomes = matrix
    _, data, _, _ = report
    groups = _groups(outcomes)
    for group, metrics in groups.items():
        assert data["groups"][group] == json.loads(
            json.dumps({n: m.to_dict() for n, m in metrics.items()})
        )
    lambdas = {run.case.name: run.smc_lambda for run in runs}
    assert [c["key"] for c in data["claims"]] == [c.key for c in CLAIMS]
    for claim, reported in zip(CLAIMS, data["claims"], strict=True):
        finding = check(claim, groups, lambdas)
        assert reported["numbers"] == pytest.approx(finding.reading.numbers, rel=1e-15), claim.key
        assert reported["verdict"] == finding.verdict.value, claim.key


def test_the_effort_claims_fail_on_the_unclamped_command(report):
    _, data, _, _ = report
    claims = {c["key"]: c for c in data["claims"]}
    for key, run in (("lambda_1000_effort", "smc_unshaped"), ("smc_fig9", "smc_zvd")):
        numbers = claims[key]["numbers"]
        assert numbers[f"{run} peak command before the clamp [N]"] > 1000.0
        assert numbers[f"{run} peak effort applied [N]"] == pytest.approx(75.0)
        assert claims[key]["verdict"] == "does not hold"
    assert claims["pid_effort"]["verdict"] == "holds"
    # the tracking of the shaped runs: good only once the shaper's delay is taken out
    assert claims["smc_fig8"]["verdict"] == "holds only against the shaped reference"
    assert set(data["verdicts"]) == {v.value for v in Verdict} and all(data["verdicts"].values())


def test_the_run_folder_holds_the_report_and_the_figures(report):
    folder, data, out, err = report
    text = (folder / "report.md").read_text()
    figures = sorted(p.name for p in folder.glob("*.png"))
    assert figures == [
        "fig10-11.png",
        "fig6-7_pid.png",
        "fig7-8_shaped.png",
        "fig8-12_smc.png",
        "fig9_smc_effort.png",
        "lambda_study.png",
    ]
    for name in figures:
        assert f"]({name})" in text and (folder / name).stat().st_size > 20_000
    assert text.index("## Claims") < text.index("## Figures")
    for claim in data["claims"]:
        assert f"**{claim['verdict']}**" in text and claim["source"] in text
    assert "15 claims:" in out and "smc_fig9" in out and "written: " in out
    assert "engine: offline simulator" in err
    assert data["graph_vs_offline_max_abs_diff"] is None and not data["claims_left_out"]


def _with(groups, run, change):
    """The groups with ``run``'s metrics changed by ``change(metrics)`` wherever it is."""
    return {
        g: {n: change(m) if n == run else m for n, m in runs.items()} for g, runs in groups.items()
    }


def _scaled_mass(m, mass, factor=None, shaped=None, raw=None):
    old = getattr(m, mass)
    new = replace(
        old,
        rms_error=old.rms_error * factor if raw is None else raw,
        rms_error_shaped=old.rms_error_shaped * factor if shaped is None else shaped,
    ) if factor is not None else replace(
        old,
        rms_error=old.rms_error if raw is None else raw,
        rms_error_shaped=old.rms_error_shaped if shaped is None else shaped,
    )  # fmt: skip
    return replace(m, **{mass: new})


def _residual(m, value):
    return replace(m, residual=replace(m.residual, residual_vibration=value))


def _command(m, value):
    return replace(m, effort=replace(m.effort, peak_command=value))


#: (claim, run altered, how, the verdict it must then get)
FLIPS = [
    (
        "shaper_delay",
        "pid_zv",
        lambda m: replace(m, shaper_delay_s=m.shaper_delay_s + 0.01),
        Verdict.FAILS,
    ),
    ("independent_design", "pid_zv", lambda m: _residual(m, 0.0), None),  # still pid_zvd
    ("pid_effort", "pid_zvd", lambda m: _command(m, 80.0), Verdict.FAILS),
    ("pid_fig6", "pid_unshaped", lambda m: replace(m, m2=m.m1), Verdict.FAILS),
    (
        "pid_fig7",
        "pid_zv",
        lambda m: _scaled_mass(m, "m2", shaped=m.m1.rms_error_shaped),
        Verdict.SHAPED_ONLY,
    ),
    (
        "pid_fig7",
        "pid_zv",
        lambda m: _scaled_mass(_scaled_mass(m, "m1", 0.01), "m2", 0.01),
        Verdict.HOLDS,
    ),
    ("pid_m2_reduced", "pid_zv", lambda m: _scaled_mass(m, "m2", raw=0.001), Verdict.HOLDS),
    ("pid_m2_reduced", "pid_zv", lambda m: _scaled_mass(m, "m2", shaped=1.0), Verdict.FAILS),
    ("lambda_m1", "smc_lambda_3000", lambda m: _scaled_mass(m, "m1", 10.0), Verdict.FAILS),
    ("lambda_1000_effort", "smc_unshaped", lambda m: _command(m, 70.0), Verdict.HOLDS),
    (
        "smc_fig8",
        "smc_zvd",
        lambda m: _scaled_mass(_scaled_mass(m, "m1", 0.01), "m2", 0.01),
        Verdict.HOLDS,
    ),
    ("smc_fig8", "smc_zvd", lambda m: _scaled_mass(m, "m2", 100.0), Verdict.FAILS),
    (
        "smc_beats_pid",
        "smc_zvd",
        lambda m: _scaled_mass(_scaled_mass(m, "m1", 0.01), "m2", 0.01),
        Verdict.HOLDS,
    ),
    ("smc_beats_pid", "smc_zvd", lambda m: _scaled_mass(m, "m1", 100.0), Verdict.FAILS),
    ("smc_fig9", "smc_zvd", lambda m: _command(m, 75.0), Verdict.HOLDS),
    ("table2_robust", "smc_zvd_b1_1_3", lambda m: _scaled_mass(m, "m1", 2.0), Verdict.FAILS),
    ("table2_robust", "smc_zvd_k1_10", lambda m: _residual(m, 1.0), Verdict.FAILS),
    ("smc_fig12", "smc_zvd", lambda m: _residual(m, 1.0), Verdict.FAILS),
    ("lambda_m2", "smc_lambda_3000", lambda m: _scaled_mass(m, "m2", 0.5), Verdict.FAILS),
    ("lambda_m2", "smc_lambda_300", lambda m: _residual(m, 0.0), Verdict.FAILS),
    (
        "conclusion",
        "pid_zv",
        lambda m: _residual(m, 0.5 * m.residual.residual_vibration),
        Verdict.HOLDS,
    ),
]


@pytest.mark.parametrize(
    ("key", "run", "change", "expected"), FLIPS, ids=[f"{f[0]}-{f[1]}" for f in FLIPS]
)
def test_a_verdict_flips_when_its_numbers_change(matrix, key, run, change, expected):
    runs, outcomes = matrix
    groups = _groups(outcomes)
    lambdas = {r.case.name: r.smc_lambda for r in runs}
    claim = next(c for c in CLAIMS if c.key == key)
    before = check(claim, groups, lambdas)
    after = check(claim, _with(groups, run, change), lambdas)
    assert after.verdict != before.verdict or expected is None, (key, before.reading.numbers)
    if expected is not None:
        assert after.verdict is expected
    else:  # independent_design: one of its four shaped runs fixed, the other still decides
        assert after.verdict is before.verdict
        fixed = _with(_with(groups, run, change), "pid_zvd", lambda m: _residual(m, 0.0))
        assert check(claim, fixed, lambdas).verdict is Verdict.HOLDS
    assert after.reading.numbers != before.reading.numbers


def test_every_claim_can_flip():
    assert {f[0] for f in FLIPS} == {c.key for c in CLAIMS}


def test_verdicts_come_from_the_readings_alone():
    assert verdict_of(Reading({}, True, False)) is Verdict.HOLDS
    assert verdict_of(Reading({}, False, True)) is Verdict.SHAPED_ONLY
    assert verdict_of(Reading({}, False, False)) is Verdict.FAILS
    tree = ast.parse(CLAIMS_SOURCE.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and node.name != "verdict_of":
            uses = [
                n
                for n in ast.walk(node)
                if isinstance(n, ast.Attribute) and n.attr in Verdict.__members__
            ]
            assert not uses, f"{node.name} names a verdict"
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "Reading":
            given = node.args[1:] + [k.value for k in node.keywords if k.arg in ("raw", "shaped")]
            assert not any(isinstance(a, ast.Constant) for a in given), (
                "a Reading with a literal truth"
            )


def test_a_run_without_its_command_cannot_be_judged_on_effort(matrix):
    _, outcomes = matrix
    groups = _with(_groups(outcomes), "smc_zvd", lambda m: _command(m, None))
    claim = next(c for c in CLAIMS if c.key == "smc_fig9")
    with pytest.raises(Exception, match="lacks the controller's command"):
        check(claim, groups, {})


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["-p", "controller.smc_lambda=5"],
            "error: -p controller.smc_lambda=5: smc_lambda is what the matrix varies",
        ),
        (
            ["--group", "lambda", "-p", "shaper.type=zv"],
            "error: -p shaper.type=zv: type is what the matrix varies",
        ),
        (["-p", "plant.m1_kg=3"], "error: -p plant.m1_kg=3: m1_kg is what the matrix varies"),
        (["-p", "mode=realtime"], "error: -p mode=realtime: the paper's matrix runs in lockstep"),
        (["-p", "plant.k2_n_m=-1"], "error: run pid_unshaped: "),
        (["--group", "nope"], "error: argument --group: invalid choice: 'nope'"),
        (["--settle-s", "-1"], "error: settle_s=-1.0 is out of range"),
    ],
)
def test_bad_input_is_refused_before_anything_runs(tmp_path, capsys, argv, message):
    assert main(["paper", "--offline", "--out", str(tmp_path / "runs"), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1, err
    assert not (tmp_path / "runs").exists()


def test_help_says_what_it_does(capsys):
    with pytest.raises(SystemExit):
        main(["paper", "--help"])
    out = capsys.readouterr().out
    for words in ("claim", "--offline", "--group", "Table II", "lambda", "report.md", "--settle-s"):
        assert words in out


def _cached(outcomes):
    return lambda planned, progress=True: {r.case.name: outcomes[r.case.name] for r in planned}


def test_json_prints_the_report_of_a_chosen_group(matrix, tmp_path, capsys, monkeypatch):
    _, outcomes = matrix
    monkeypatch.setattr(paper_command, "simulate_all", _cached(outcomes))
    assert main(["paper", "--offline", "--group", "shaped", "--json", "--out", str(tmp_path)]) == 0
    printed = json.loads(capsys.readouterr().out)
    (folder,) = tmp_path.iterdir()
    assert printed == json.loads((folder / "report.json").read_text())
    assert list(printed["groups"]) == ["shaped"] and set(printed["runs"]) == {"pid_zv", "smc_zvd"}
    assert [c["key"] for c in printed["claims"]] == ["smc_beats_pid"]
    assert len(printed["claims_left_out"]) == len(CLAIMS) - 1
    assert sorted(p.name for p in folder.glob("*.png")) == ["fig7-8_shaped.png"]


def test_a_graph_run_that_fails_keeps_the_runs_that_finished(matrix, tmp_path, capsys, monkeypatch):
    _, outcomes = matrix
    calls = []

    def graph_signals(path, folder, values):
        calls.append(folder.name)
        if len(calls) == 2:
            raise OSError(28, "No space left on device", str(folder))
        return outcomes[folder.name].signals

    monkeypatch.setattr(paper_command, "simulate_all", _cached(outcomes))
    monkeypatch.setattr(paper_command, "check_graph_files", lambda paths: None)
    monkeypatch.setattr(paper, "graph_signals", graph_signals)
    assert main(["paper", "--group", "shaped", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "[2/2] smc_zvd: running ..." in err and err.rstrip().endswith("No space left on device")
    (folder,) = tmp_path.iterdir()
    assert sorted(p.name for p in folder.iterdir()) == ["INCOMPLETE.txt", "pid_zv"]
    assert "stopped during smc_zvd" in (folder / "INCOMPLETE.txt").read_text()


def test_each_verdict_states_its_margin_from_its_numbers(report):
    _, data, out, _ = report
    claims = {c["key"]: c for c in data["claims"]}
    conclusion = claims["conclusion"]
    margin = conclusion["margins"]["raw"]  # the reduction nearest its 90 % line
    reductions = {k: v for k, v in conclusion["numbers"].items() if k.endswith("reduction [%]")}
    assert margin["value"] == min(reductions.values()) and margin["line"] == 90.0
    assert margin["margin"] == pytest.approx(margin["value"] - 90.0)
    assert (margin["margin"] >= 0) == (conclusion["verdict"] == "holds")
    for claim in data["claims"]:  # a margin's sign is its reference's verdict
        for ref, holds in (
            ("raw", "holds_vs_raw_reference"),
            ("shaped", "holds_vs_shaped_reference"),
        ):
            assert (claim["margins"][ref]["margin"] >= 0) == claim[holds], claim["key"]
    assert f"against the 90 % line: {margin['margin']:+.3g} points" in out


def test_a_claim_the_references_disagree_on_says_so_in_its_verdict_line(report):
    folder, data, out, _ = report
    table2 = next(c for c in data["claims"] if c["key"] == "table2_robust")
    split = [
        c for c in data["claims"] if c["holds_vs_raw_reference"] != c["holds_vs_shaped_reference"]
    ]
    assert table2 in split  # holds against the unshaped reference, not against the shaped one
    worst = table2["numbers"]["worst end / nominal rms error vs shaped"]
    assert worst > 1.5 and table2["margins"]["shaped"]["value"] == worst
    line = next(x for x in out.splitlines() if x.strip().startswith("holds against the unshaped"))
    assert (
        f"fails against the shaped reference (worst end / nominal rms error vs shaped {worst:.4g} x"
        in line
    )
    assert "fails against the shaped reference" in (folder / "report.md").read_text()


def test_the_window_start_that_flips_a_verdict_is_found(matrix, report):
    runs, outcomes = matrix
    _, data, out, _ = report
    signals = {name: outcome.signals for name, outcome in outcomes.items()}
    groups = list(paper.GROUPS)
    claims = {c["key"]: c for c in data["claims"]}
    flip = claims["conclusion"]["window_flip"]  # 89 % against 90 %: a knife edge
    assert 0 < flip["later_s"] < paper.FLIP_SCAN_S and flip["earlier_s"] is None
    before = paper._verdicts(signals, groups, flip["later_s"] - paper.FLIP_RESOLUTION_S, runs)
    after = paper._verdicts(signals, groups, flip["later_s"], runs)
    assert before["conclusion"] == claims["conclusion"]["verdict"] != after["conclusion"]
    assert after["conclusion"] == flip["verdict_later"]
    assert (
        f'flips to "{flip["verdict_later"]}" if the window opens {flip["later_s"]:.3f} s later'
        in out
    )
    steady = claims["pid_effort"]["window_flip"]  # the command's peak is not in the window
    assert steady["later_s"] is None and steady["scanned_later_s"] == paper.FLIP_SCAN_S


def test_the_report_states_the_impulse_placement(report):
    folder, _, out, _ = report
    line = "Shaper impulse placement (`shaper.placement`): modal (each impulse between two"
    assert line in out and line in (folder / "report.md").read_text()
