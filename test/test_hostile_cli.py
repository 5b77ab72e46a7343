"""Hostile command lines: every subcommand refuses bad input in one line, never a traceback.

Each case runs ``shaped_control.cli.main`` in this process (an exception that escapes it
fails the test), then a few run as ``python -m shaped_control`` to see the real stderr.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from shaped_control.cli import main
from shaped_control.commands._shared.labels import bag_labels
from shaped_control.commands._shared.output import figure_path, json_text

#: A commissioning of a robot's joint, every limit given (nothing runs before the checks).
ROBOT = ["commission", "--robot", "--joint", "j", "--span", "0", "1", "--max-velocity", "1"]
ROBOT += ["--max-acceleration", "1"]
# FILE and DIR stand for a file and a folder of the test; BAG for a file that is no bag.
HOSTILE = [
    (["simulate", "--plot", "x.txt"], "'.txt' is not a figure format: expected one of "),
    (["simulate", "--plot", "FILE/x.png"], "is a file, not a folder"),
    (["simulate", "--settle-s", "abc"], "argument --settle-s: invalid float value: 'abc'"),
    (["simulate", "--settle-s", "nan"], "settle_s=nan is not finite"),
    (["simulate", "--params-file", "FILE"], "error: "),
    (["simulate", "--bogus"], "unrecognized arguments: --bogus"),
    (
        ["shaper", "zv", "--wn", "10", "--zeta", "0.05", "--dt", "1e-300"],
        "--dt=1e-300 is out of range",
    ),
    (["shaper", "zv", "--wn", "1e400", "--zeta", "0.05"], "is not finite"),
    (["shaper", "zv", "--wn", "10"], "the following arguments are required: --zeta"),
    (["analyze"], "the following arguments are required: BAG"),
    (["analyze", "DIR", "--no-plots"], "holds no .mcap file"),
    (["analyze", "BAG", "--no-plots"], "is not an MCAP file"),
    (["analyze", "nowhere", "--no-plots"], "bag nowhere does not exist"),
    (["analyze", "BAG", "--umax", "inf"], "--umax=inf is not finite"),
    (["analyze", "BAG", "--umax", "1e308"], "--umax=1e+308 is out of range: expected umax_n"),
    (["shaper", "ZV", "--wn", "1e308", "--zeta", "0.05"], "--wn=1e+308 is out of range"),
    (["shaper", "zv", "--wn", "1e-300", "--zeta", "0.05", "--dt", "0.001"], "at most 100000"),
    (["analyze", "BAG", "--plots", "FILE"], "--plots "),
    (
        ["replay", "BAG", "--rate", "1e-300"],
        "rate=1e-300 is out of range for replay: expected 0.01 <= rate <= 100",
    ),
    (["replay", "BAG", "--rate", "1e300"], "rate=1e+300 is out of range for replay"),
    (["replay", "BAG", "--clock", "1e9"], "clock_hz=1000000000.0 is out of range"),
    (["replay", "BAG", "--start-offset", "-1"], "start_offset_s=-1.0 is out of range"),
    (
        ["run", "--out", "FILE", "--offline", "pid_zv"],
        "--out 'FILE': 'FILE' is a file, not a folder",
    ),
    (["run", "--offline", "pid_zv", "no_such"], "scenario 'no_such'"),
    (["params", "nonode"], "node='nonode' is not a node of the graph"),
    (["nosuchcommand"], "invalid choice: 'nosuchcommand'"),
    (
        [*ROBOT, "--state-topic", "bad topic"],
        "--state-topic '/bad topic' is not a topic name",
    ),
    ([*ROBOT, "--controller", "a b"], "--controller '/a b/commands' is not a topic name"),
]


@pytest.fixture
def places(tmp_path, monkeypatch):
    """FILE, DIR and BAG in a folder of their own, which is also the working folder."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("a file")
    (tmp_path / "DIR").mkdir()
    (tmp_path / "BAG").write_bytes(b"\x89MCAX not a bag")
    return tmp_path


@pytest.mark.parametrize(("argv", "expected"), HOSTILE, ids=[" ".join(a) for a, _ in HOSTILE])
def test_hostile_input_is_one_line_and_status_2(places, capsys, argv, expected):
    code = main(argv)
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2, captured
    assert len(lines) == 1 and lines[0].startswith("error: "), captured.err
    assert expected in lines[0]
    assert not any(places.glob("*.png")) and not any((places / "DIR").iterdir())


def test_a_robot_time_out_is_said_as_given(tmp_path):
    """No robot: the time-out is said as given (0.5 s was said '0 s'), its folder kept."""
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control", *ROBOT, "--timeout-s", "0.5"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path, check=False,
    )  # fmt: skip
    assert done.returncode == 2 and "Traceback" not in done.stderr
    last = done.stderr.splitlines()[-1]
    assert last == "error: no message on /joint_states within 0.5 s (wall time)", done.stderr


@pytest.mark.parametrize(
    "argv",
    [["simulate", "--plot", "x.txt"], ["replay", "nowhere", "--rate", "1e-300"], ["bogus"]],
)
def test_the_real_process_prints_one_line_too(tmp_path, argv):
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control", *argv],
        capture_output=True, text=True, timeout=60, cwd=tmp_path, check=False,
        env={**__import__("os").environ, "PYTHONPATH": str(Path(__file__).parents[1])},
    )  # fmt: skip
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("error: ")


def test_plot_goes_exactly_where_it_says(tmp_path, capsys):
    short = ["-p", "trajectory.hold_s=0.5"]
    (tmp_path / "figs").mkdir()
    for given, written in (
        ("figs", tmp_path / "figs" / "defaults.png"),
        ("noext", tmp_path / "noext.png"),
        ("deep/er/run.svg", tmp_path / "deep" / "er" / "run.svg"),
    ):
        assert main(["simulate", *short, "--plot", str(tmp_path / given)]) == 0
        out = capsys.readouterr().out
        assert f"plot: {written}\n" in out
        assert written.stat().st_size > 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["deep", "figs", "noext.png"]


def test_figure_path_refuses_what_matplotlib_cannot_write(tmp_path):
    assert figure_path("--plot", tmp_path / "a.PDF", "x") == tmp_path / "a.PDF"
    with pytest.raises(
        Exception, match=r"'\.yaml' is not a figure format: expected one of .*\.png"
    ):
        figure_path("--plot", tmp_path / "a.yaml", "x")


def test_json_has_no_nan_or_infinity():
    text = json_text({"a": math.nan, "b": [1.0, math.inf, -math.inf], "c": {"d": 2.5}})
    assert json.loads(text) == {"a": None, "b": [1.0, None, None], "c": {"d": 2.5}}
    assert "NaN" not in text and "Infinity" not in text


def test_bag_labels_are_unambiguous(tmp_path):
    for run in ("r1", "r2"):
        (tmp_path / run / "pid_zv_bag").mkdir(parents=True)
    one, two = str(tmp_path / "r1" / "pid_zv_bag"), str(tmp_path / "r2" / "pid_zv_bag")
    assert bag_labels([one]) == ["pid_zv"]
    assert bag_labels([one, two]) == ["r1/pid_zv", "r2/pid_zv"]
    assert bag_labels([one, one]) == ["pid_zv", "pid_zv #2"]
    assert bag_labels([str(tmp_path / "comparison.mcap")])[0].endswith("/comparison")
