"""The node executables on the command line: --help, one-line errors, exit codes, the summary.

Each executable runs as ``python -m shaped_control.nodes.<name>`` in a subprocess with a
timeout that only bounds a hang (WAIT_S). --help and every refusal must come before anything starts (no ROS node, no
bag); a refusal is one line ``error: ...`` with exit status 2 and never a traceback.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from node_helpers import SHORT_TRAJECTORY, WAIT_S, write_params

from shaped_control.bag.reader import open_bag
from shaped_control.core.parameters import node_parameters
from shaped_control.nodes.graph import GraphResult, summary
from shaped_control.nodes.recorder import USAGE as RECORDER_USAGE

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CONFIG = Path(__file__).resolve().parents[2] / "config"
LOOP_NODES = ("trajectory", "shaper", "controller", "plant")
EXECUTABLES = (*LOOP_NODES, "recorder", "graph")
TOPICS = {
    "trajectory": ("/reference/raw", "/clock"),
    "shaper": ("/reference/raw", "/reference/shaped"),
    "controller": ("/reference/shaped", "/plant/measured", "/plant/effort", "/diagnostics"),
    "plant": ("/plant/effort", "/plant/measured", "/plant/truth", "/clock"),
    "recorder": (),
    "graph": ("/clock", "/reference/raw", "/reference/shaped", "/plant/effort", "/plant/truth"),
}


def run(name: str, *argv: str, cwd: Path, timeout_s: float = WAIT_S) -> subprocess.CompletedProcess:
    """Run one executable to its end; a refusal must not need the timeout."""
    return subprocess.run(
        [sys.executable, "-m", f"shaped_control.nodes.{name}", *argv],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
        cwd=cwd,
    )


def assert_refused(done: subprocess.CompletedProcess, *expected: str) -> str:
    """Exit 2 with exactly one line on stderr, ``error: ...``, containing ``expected``."""
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == 2, (done.returncode, done.stdout, done.stderr)
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    line = lines[0]
    assert line.startswith("error: "), line
    for text in expected:
        assert text in line, (text, line)
    return line


# -- --help ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", EXECUTABLES)
def test_help_says_what_the_node_does_its_topics_and_parameters_and_starts_nothing(name, tmp_path):
    done = run(name, "--help", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # no node started: not one log line
    assert not list(tmp_path.iterdir())  # the recorder made no bag
    text = done.stdout
    module = __import__(f"shaped_control.nodes.{name}", fromlist=["__doc__"])
    said = getattr(module, "HELP", module.__doc__)  # the graph's help is for its users
    assert said.splitlines()[0] in text
    for topic in TOPICS[name]:
        assert topic in text, topic
    if name in LOOP_NODES:
        for spec in node_parameters(name):
            assert f"  {spec.name} = " in text, spec.name
            if spec.unit:
                assert f" {spec.unit}  (" in text
    elif name == "graph":
        for role in LOOP_NODES:
            for spec in node_parameters(role):
                assert f"    {spec.name} = " in text, (role, spec.name)
        assert "--record" in text and "--keep-running" in text
    else:
        for parameter in RECORDER_USAGE.parameter_names:
            assert f"  {parameter} = " in text, parameter


def test_help_shows_ranges_defaults_and_read_only():
    from shaped_control.nodes.shaper import USAGE

    assert "zeta = 0.05  (0 <= x <= 0.999, settable at runtime)" in USAGE.parameters
    assert "type = 'zv'  (one of none / zv / zvd" in USAGE.parameters
    assert "order = 2  (0 <= x <= 20" in USAGE.parameters
    assert "mode = 'lockstep'  (one of lockstep / realtime, read-only)" in USAGE.parameters


@pytest.mark.parametrize("name", EXECUTABLES)
def test_an_unknown_argument_is_refused(name, tmp_path):
    done = run(name, "--bogus", "--ros-args", "-p", "mode:=lockstep", cwd=tmp_path)
    assert_refused(done, "--bogus", f"{name} --help")
    assert not list(tmp_path.iterdir())


def test_unknown_ros_arguments_are_one_line(tmp_path):
    assert_refused(run("controller", "--ros-args", "--no-such-flag", cwd=tmp_path), "--no-such")


# -- params files ----------------------------------------------------------------------------


@pytest.fixture
def bad_files(tmp_path) -> dict[str, Path]:
    files = {
        "missing": tmp_path / "nosuch.yaml",
        "malformed": tmp_path / "malformed.yaml",
        "list": tmp_path / "list.yaml",
        "no_ros_parameters": tmp_path / "flat.yaml",
    }
    files["malformed"].write_text("controller: [1,\n", encoding="utf-8")
    files["list"].write_text("- 1\n- 2\n", encoding="utf-8")
    files["no_ros_parameters"].write_text("controller:\n  kp: 5.0\n", encoding="utf-8")
    return files


REASONS = {
    "missing": "No such file or directory",
    "malformed": "is not valid YAML",
    "list": "must map node names to sections",
    "no_ros_parameters": "outside 'ros__parameters'",
}


@pytest.mark.parametrize("case", sorted(REASONS))
@pytest.mark.parametrize("name", EXECUTABLES)
def test_a_bad_params_file_is_one_line_naming_the_file_and_why(name, case, bad_files, tmp_path):
    path = bad_files[case]
    done = run(name, "--ros-args", "--params-file", str(path), cwd=tmp_path)
    assert_refused(done, str(path), REASONS[case])


@pytest.mark.parametrize(
    ("sections", "message"),
    [
        ({"controler": {"kp": 5.0}}, "section 'controler' is not a node of the graph"),
        ({"shaper": {"shapr": "zv"}}, "shaper.shapr is not a parameter of shaper"),
        ({"shaper": {"wn_rads": 9.0}}, "shaper.wn_rads is not a parameter of shaper"),
        ({"shaper": {"zeta": 2.0}}, "shaper.zeta=2.0 is out of range"),
    ],
    ids=["section", "shapr", "wn_rads", "range"],
)
def test_graph_refuses_a_params_file_with_a_typo(sections, message, tmp_path):
    params = write_params(tmp_path / "typo.yaml", sections)
    done = run("graph", "--ros-args", "--params-file", str(params), cwd=tmp_path)
    assert_refused(done, str(params), message)


def test_graph_refuses_a_typo_in_a_command_line_override(tmp_path):
    done = run("graph", "--ros-args", "-p", "controller:kpp:=3.0", cwd=tmp_path)
    assert_refused(done, "controller.kpp is not a parameter of controller: expected one of")


@pytest.mark.parametrize(
    ("name", "how", "message"),
    [
        ("controller", ["-p", "kpp:=3.0"], "controller.kpp is not a parameter of controller"),
        ("shaper", ["-p", "shaper:shapr:=zvd"], "shaper.shapr is not a parameter of shaper"),
        ("plant", "file", "plant.m1 is not a parameter of plant"),
        ("recorder", ["-p", "output_dirr:=x"], "recorder.output_dirr is not a parameter"),
    ],
    ids=["controller", "shaper", "plant_file", "recorder"],
)
def test_a_single_node_refuses_a_parameter_it_does_not_declare(name, how, message, tmp_path):
    if how == "file":
        params = write_params(
            tmp_path / "typo.yaml", {"/**": {"mode": "lockstep"}, name: {"m1": 5}}
        )
        how = ["--params-file", str(params)]
    done = run(name, "--ros-args", *how, cwd=tmp_path)
    line = assert_refused(done, message, "expected one of")
    assert "use_sim_time" not in line
    assert not (tmp_path / "runs").exists()  # the recorder opened no bag


def test_recorder_takes_a_scenario_file_with_shared_parameters(tmp_path):
    """The /** section (mode, control_period_s) is for the loop nodes: no refusal."""
    command = [sys.executable, "-m", "shaped_control.nodes.recorder", "--ros-args"]
    command += ["--params-file", str(CONFIG / "pid_zv.yaml"), "-p", f"output_dir:={tmp_path}"]
    command += ["-p", "run_name:=bag", "-p", "use_sim_time:=false"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: (tmp_path / "bag").is_dir() or process.poll() is not None, WAIT_S)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=WAIT_S)
    finally:
        if process.poll() is None:
            process.kill()
    # stopped while it starts (the bag is made before the first spin): interrupted, 130
    assert process.returncode in (0, 130), err
    assert process.returncode == 0 or err.strip().splitlines()[-1] == "interrupted", err
    assert "Traceback" not in err and "error:" not in err
    assert (tmp_path / "bag" / "metadata.yaml").is_file()


def test_recording_to_an_existing_file_is_one_line(tmp_path):
    taken = tmp_path / "a_file"
    taken.write_text("not a directory", encoding="utf-8")
    done = run("graph", "--record", str(taken), cwd=tmp_path)
    assert_refused(done, f"cannot record to {taken}: Not a directory")
    done = run("recorder", "--ros-args", "-p", f"output_dir:={taken}", cwd=tmp_path)
    assert_refused(done, f"cannot record to {taken}: Not a directory")


def test_a_plant_started_alone_says_what_it_waits_for(tmp_path):
    command = [sys.executable, "-m", "shaped_control.nodes.plant"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "RCUTILS_LOGGING_BUFFERED_STREAM": "0"}
    said = "lockstep: waiting for a publisher of /plant/effort (the controller)"
    log = tmp_path / "plant.log"
    with log.open("w") as stream:
        process = subprocess.Popen(
            command, stdout=stream, stderr=subprocess.STDOUT, text=True, env=env, cwd=tmp_path
        )
        try:  # until it says so (an event), however slowly a loaded machine starts it
            _wait_for(lambda: said in log.read_text() or process.poll() is not None, WAIT_S)
            process.send_signal(signal.SIGINT)
            process.wait(timeout=WAIT_S)
        finally:
            if process.poll() is None:
                process.kill()
    out = log.read_text()
    assert process.returncode == 0, out
    assert said in out


# -- the graph's final line and its signals --------------------------------------------------


def test_graph_prints_its_run_the_controller_and_the_shaper(tmp_path):
    params = write_params(
        tmp_path / "short.yaml",
        {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 0.2}, "shaper": {"type": "zvd"}},
    )
    done = run("graph", "--ros-args", "--params-file", str(params), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("200 steps to t=0.199 s in "), done.stdout
    assert "controller pid, shaper zvd;" in done.stdout
    assert "late ticks" not in done.stdout  # lockstep runs as fast as it can


def _fake_graph(lockstep: bool, period_s: float = 0.001) -> SimpleNamespace:
    def node(**values):
        return SimpleNamespace(parameters=SimpleNamespace(values=values))

    return SimpleNamespace(
        lockstep=lockstep,
        controller=node(type="smc"),
        shaper=node(type="ei"),
        plant=node(control_period_s=period_s),
    )


def _result(t_s: np.ndarray, wall_s: float) -> GraphResult:
    n = len(t_s)
    return GraphResult(
        t_s=t_s,
        state=np.zeros((n, 4)),
        effort_n=np.linspace(-3.0, 2.0, n),
        command_n=np.linspace(-3.0, 2.0, n),
        raw_pos=np.zeros(n),
        shaped_pos=np.zeros(n),
        umax_n=75.0,
        wall_s=wall_s,
        finished=True,
    )


def test_realtime_summary_counts_from_the_first_sample_and_names_a_slow_loop():
    epoch = 1_797_278_421.0  # realtime stamps are wall-clock time
    t_s = epoch + np.arange(567) * 0.002
    line = summary(_fake_graph(lockstep=False), _result(t_s, wall_s=1.0))
    assert line.startswith("567 steps to t=1.132 s in 1.00 s wall (567 steps/s)"), line
    assert "controller smc, shaper ei" in line
    assert "peak |u| = 3.00 N" in line
    assert line.endswith("567 steps/s for a 1000 Hz loop: the plant caught up on late ticks")
    assert str(int(epoch)) not in line


def test_summary_of_a_loop_at_its_rate_and_of_an_empty_run():
    t_s = 5.0 + np.arange(1000) * 0.001
    assert "late ticks" not in summary(_fake_graph(lockstep=False), _result(t_s, wall_s=1.0))
    assert "late ticks" not in summary(_fake_graph(lockstep=True), _result(t_s, wall_s=10.0))
    empty = summary(_fake_graph(lockstep=False), _result(np.zeros(0), wall_s=0.0))
    assert empty.startswith("0 steps to t=0.000 s"), empty


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_graph_stopped_by_a_signal_says_when_exits_128_plus_it_and_finishes_the_bag(
    signum, tmp_path
):
    command = [sys.executable, "-m", "shaped_control.nodes.graph", "--record", str(tmp_path)]
    command += ["--ros-args", "-p", "plant:duration_s:=600.0", "--log-level", "warn"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: any(tmp_path.glob("*/*.mcap")) or process.poll() is not None, WAIT_S)
        time.sleep(1.0)  # into the run
        process.send_signal(signum)
        out, err = process.communicate(timeout=WAIT_S)
    finally:
        if process.poll() is None:
            process.kill()
    assert "Traceback" not in err, err
    assert process.returncode == 128 + signum, (process.returncode, out, err)
    assert "interrupted at t=" in err and f"({signum.name})" in err, err
    assert " steps to t=" in out
    bag = next(p for p in tmp_path.iterdir() if p.is_dir())
    assert (bag / "metadata.yaml").is_file()
    assert not open_bag(bag).truncated  # finished cleanly


def _wait_for(condition, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)
