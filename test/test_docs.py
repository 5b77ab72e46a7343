"""README.md and docs/: every number is a run's, every link resolves, every command is run.

The numbers and outputs are checked against the files ``scripts/doc_numbers.py`` writes
from runs (``docs/numbers.json``, ``docs/outputs/``): reading them is cheap, running them
is the script's job. Each command a ``bash`` block shows is run here, in full or in its
``--help`` form (every option it uses must be one the executable has), or is listed in
SKIP with the reason it cannot be run here.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import os
import re
import shlex
import signal
import subprocess
import time
from functools import cache
from pathlib import Path

import pytest

from shaped_control.cli import main

ROOT = Path(__file__).resolve().parents[1]
_SPEC = importlib.util.spec_from_file_location("doc_numbers", ROOT / "scripts" / "doc_numbers.py")
doc_numbers = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(doc_numbers)

FILES = doc_numbers.markdown_files()


@cache
def numbers() -> dict:
    """docs/numbers.json, as scripts/doc_numbers.py wrote it."""
    return json.loads(doc_numbers.NUMBERS.read_text(encoding="utf-8"))


#: Commands that cannot run here, by how they start, and why.
SKIP = {
    "ros2 ": "needs the ros2 CLI (a ROS 2 Jazzy install; the venv has rclpy, not ros2cli)",
    "colcon ": "needs a ROS 2 Jazzy install and a colcon workspace",
    "mkdir -p ~/ws/src": "makes a colcon workspace (a ROS 2 Jazzy install)",
    "git clone": "clones this repository into the colcon workspace",
    "cd ~/ws": "a colcon workspace (a ROS 2 Jazzy install)",
    "source install/setup.bash": "a colcon workspace (a ROS 2 Jazzy install)",
    "P=install/": "names a params file of a colcon install, for the ros2 commands after it",
    "./run.sh": "scripts/doc_numbers.py runs its job (shaped-control run); the output is checked",
    "./test.sh": "the test suite itself (.ci/run runs it)",
    ".venv/bin/ruff": "./test.sh runs ruff before pytest",
    "source scripts/env.sh": "the environment these tests run in",
    "export PATH=": "puts .venv/bin on PATH: these tests run with it there",
    "bench/run --size tiny": "test/test_bench.py runs it",
    "dask ": "starts a dask.distributed scheduler on machines of a cluster",
    "NUMBA_NUM_THREADS=1 dask": "starts dask.distributed workers on machines of a cluster",
}

#: Commands run in full by a test here, by how they start.
RUN_IN_FULL = {
    start: "test_record_analyse_and_replay_as_the_docs_show"
    for start in (
        "RT=",
        "recorder --ros-args",
        "plant --ros-args",
        "controller --ros-args",
        "replay runs/",
        "kill -INT",
        "sleep ",
        "wait",
    )
}
#: What the --help forms check: the package's own executables.
RUNNABLE = (
    "shaped-control ",
    "graph ",
    "mujoco_plant ",
    "bench/run",
    "recorder ",
    "plant ",
    "controller ",
    "replay ",
    "command_shaper ",
)


def fenced(text: str, languages: str = "bash") -> list[str]:
    """The bodies of the fenced blocks of these languages."""
    pattern = rf"^```(?:{languages})\n(.*?)^```"
    return [m.group(1) for m in re.finditer(pattern, text, re.M | re.S)]


def shell_commands(block: str) -> list[str]:
    """The commands of a shell block: continuations joined, comments and `&` dropped."""
    commands, current = [], ""
    for line in block.splitlines():
        current += line.rstrip()
        if current.endswith("\\"):
            current = current[:-1].rstrip() + " "
            continue
        command = "" if current.lstrip().startswith("#") else re.sub(r"\s+#.*$", "", current)
        parts = (part.strip().removesuffix("&").strip() for part in command.split(" && "))
        commands += [re.sub(r"\s+", " ", part) for part in parts if part]
        current = ""
    return commands


def shown_commands() -> list[tuple[str, str]]:
    """(file, command) of every command in a bash block of README.md and docs/."""
    return [
        (path.name, command)
        for path in FILES
        for block in fenced(path.read_text(encoding="utf-8"))
        for command in shell_commands(block)
    ]


def skip_reason(command: str) -> str | None:
    """Why a command is not run here, or None."""
    return next((why for start, why in SKIP.items() if command.startswith(start)), None)


@cache
def help_text(executable: str, subcommand: str | None) -> str:
    """``executable [subcommand] --help``, in this process for ``shaped-control``."""
    if executable == "shaped-control":
        return _cli_help(subcommand)
    path = ROOT / executable if executable.startswith("bench/") else executable
    done = subprocess.run([str(path), "--help"], capture_output=True, text=True, check=False,
                          env=os.environ, timeout=120)  # fmt: skip
    assert done.returncode == 0, f"{executable} --help: {done.stderr}"
    return done.stdout


def _cli_help(subcommand: str | None) -> str:
    """``shaped-control SUBCOMMAND --help`` through the CLI's own main."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as done:
        main([subcommand, "--help"] if subcommand else ["--help"])
    assert done.value.code == 0
    return out.getvalue()


def used_options(command: str) -> list[str]:
    """The long options a command line uses before any ``--ros-args``."""
    head = command.split(" --ros-args", 1)[0]
    return sorted(set(re.findall(r"(?<![\w-])(--[a-z][\w-]*)", head)))


# ---- numbers ---------------------------------------------------------------------------


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_marked_number_is_the_runs(path):
    text = path.read_text(encoding="utf-8")
    wrong = [
        w for m in doc_numbers.NUM.finditer(text) if (w := doc_numbers.check_marker(numbers(), m))
    ]
    assert not wrong, "\n".join(wrong) + "\n(scripts/doc_numbers.py --fill writes the runs')"


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_output_block_is_the_runs(path):
    for name, shown in doc_numbers.outputs_in(path.read_text(encoding="utf-8")):
        kept = (doc_numbers.OUTPUTS / f"{name}.txt").read_text(encoding="utf-8")
        assert shown == kept, f"{path.name}: output {name} differs from docs/outputs/{name}.txt"


def test_the_bench_numbers_and_tables_are_the_committed_results():
    fresh, tables = doc_numbers.bench_numbers()
    kept = {k: v for k, v in numbers().items() if k.startswith("bench.") and k != "bench.wall_s"}
    stale = sorted(k for k in fresh.keys() | kept.keys() if fresh.get(k) != kept.get(k))
    assert not stale, f"{stale[:5]}: run python scripts/doc_numbers.py --only bench --fill"
    for name, table in tables.items():
        kept_table = (doc_numbers.OUTPUTS / f"{name}.txt").read_text(encoding="utf-8")
        assert kept_table == table, f"docs/outputs/{name}.txt: run doc_numbers.py --only bench"


def _bench_document(tmp_path, monkeypatch, **target) -> tuple[dict, dict]:
    """bench_numbers of one result, written as bench/run writes it, in a scratch results folder."""
    from bench.harness import Comparison, Outcome

    comparison = Comparison(name="Monte Carlo on Dask, local:2 vs local:1", unit="rows/s",
                            ours=float, references={"local:1": float}, **target)  # fmt: skip
    outcome = Outcome(comparison, rounds=[{"ours": 1200.0, "local:1": 700.0}], loads=[0.5])
    outcome.extras = [{"ours": {"workers_for_1e8_rows_hour": 47}, "local:1": {"rows": 3000}}]
    document = {"machine": {"cpus": 2, "cpu_model": "AMD EPYC", "memory_gb": 23.5,
                            "platform": "Linux", "python": "3.11.7"},
                "size": "tiny", "rounds": 1, "started_utc": "20261218T190000Z",
                "comparisons": [outcome.to_dict()]}  # fmt: skip
    (tmp_path / "dask.json").write_text(json.dumps(document), encoding="utf-8")
    monkeypatch.setattr(doc_numbers, "RESULTS", tmp_path)
    return doc_numbers.bench_numbers()


def test_the_bench_job_reads_any_result_by_comparison_side_and_field(tmp_path, monkeypatch):
    keys, tables = _bench_document(tmp_path, monkeypatch, target="x", target_ratio=1.6)
    latest = "bench.latest.Monte_Carlo_on_Dask_local_2_vs_local_1"
    assert keys[f"{latest}.median.ours"] == keys["bench.dask.Monte_Carlo_on_Dask_local_2_vs_local_1.median.ours"] == 1200.0  # fmt: skip
    assert keys[f"{latest}.ratio.local_1"] == pytest.approx(1200 / 700)
    assert keys[f"{latest}.met"] == "yes" and keys[f"{latest}.checks.ratio.met"] == "yes"
    assert keys[f"{latest}.median_extras.ours.workers_for_1e8_rows_hour"] == 47
    assert keys[f"{latest}.run"] == "dask" and keys[f"{latest}.worst.local_1"] == 700.0
    assert keys["bench.newest.machine"] == "2 CPUs (AMD EPYC), 23.5 GB, Linux, Python 3.11.7"
    assert keys["bench.newest.date"] == "2026-12-18 19:00 UTC"
    assert keys["bench.newest.load"] == "0.5 to 0.5"
    assert "| ratio vs local:1: 1.714 | >= 1.6 | yes | `dask` |" in tables["bench-targets"]
    assert "| ours | 1,200 | 1,200 | – | – | – | 47 | `dask` |" in tables["bench-dask"]
    assert "not measured yet (`bench/run --only realtime`)" in tables["bench-realtime"]
    text = "<!-- num:bench.latest.Monte_Carlo_on_Dask_local_2_vs_local_1.met -->no<!-- /num -->"
    assert doc_numbers.filled(text, keys) == text.replace(">no<", ">yes<")
    keys, _ = _bench_document(tmp_path, monkeypatch, target="x", target_ratio=2.0)
    assert keys[f"{latest}.met"] == "no"


#: Numbers in the headline and the claims that are definitions, not measurements.
NOT_MEASURED = re.compile(
    r"ROS 2|Jazzy|10 rad/s|5 % damping|Python 3\.1[0-3]|3\.10 to 3\.13|Figs?\. ?[\d-]+|"
    r"Sec\. [IVX\-A-C]+|eqs?\. [\d, ]+|75 N|90 %|λ = 1000|Table I+|[Tt]wo|x[12]|m[12]|8765"
)


def unmarked_numbers(text: str) -> list[str]:
    """Numbers outside markers, code, links and definitions."""
    text = doc_numbers.NUM.sub("", text)
    text = re.sub(r"```.*?```|`[^`]*`|\]\([^)]*\)|<!--.*?-->", "", text, flags=re.S)
    text = NOT_MEASURED.sub("", text)
    return re.findall(r"(?<![\w.])\d[\d,.]*", text)


def test_the_headline_has_no_unmarked_number():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    headline = readme.split("## Quick start", 1)[0]
    assert unmarked_numbers(headline) == []


def test_the_claims_table_has_no_unmarked_number():
    paper = (ROOT / "docs" / "paper.md").read_text(encoding="utf-8")
    rows = [line for line in paper.splitlines() if line.startswith("| ") and "verdict" not in line]
    cells = ["|".join(row.split("|")[3:]) for row in rows]  # the verdict and its numbers
    assert unmarked_numbers("\n".join(cells)) == []


# ---- links -----------------------------------------------------------------------------


def anchors(path: Path) -> set[str]:
    """GitHub's anchors of a page's headings."""
    text = re.sub(r"^```.*?^```", "", path.read_text(encoding="utf-8"), flags=re.M | re.S)
    heads = re.findall(r"^#+ (.+)$", text, re.M)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in heads}


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_link_resolves(path):
    text = re.sub(r"^```.*?^```", "", path.read_text(encoding="utf-8"), flags=re.M | re.S)
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if target.startswith(("http://", "https://")):
            continue
        file, _, anchor = target.partition("#")
        where = (path.parent / file).resolve() if file else path
        assert where.exists(), f"{path.name}: {target}: no such file"
        if anchor:
            assert anchor in anchors(where), f"{path.name}: {target}: no such heading"


def test_every_docs_page_is_linked_from_the_front_page():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert f"](docs/{page.name})" in readme, page.name


# ---- commands --------------------------------------------------------------------------


def test_every_shown_command_is_run_or_skipped_with_a_reason():
    for file, command in shown_commands():
        in_full = any(command.startswith(start) for start in RUN_IN_FULL)
        assert skip_reason(command) or command.startswith(RUNNABLE) or in_full, (
            f"{file}: `{command}` is neither run by test/test_docs.py nor in its SKIP list"
        )


HELP_FORMS = sorted({c for _, c in shown_commands() if c.startswith(RUNNABLE)})


@pytest.mark.parametrize("command", HELP_FORMS)
def test_every_option_a_command_shows_is_the_executables(command):
    words = shlex.split(command.replace("|", " "))
    executable = words[0]
    sub = words[1] if executable == "shaped-control" and len(words) > 1 else None
    text = help_text(executable, sub)
    missing = [option for option in used_options(command) if option not in text]
    assert not missing, f"`{command}`: {missing} not in `{executable} {sub or ''} --help`"


def block_after(path: Path, words: str) -> str:
    """The first bash block of a page after the paragraph that contains ``words``."""
    text = path.read_text(encoding="utf-8")
    return fenced(text[text.index(words) :])[0]


def bash(script: str, where: Path, timeout_s: float = 600) -> subprocess.CompletedProcess:
    """Run shell lines as a user would, in ``where`` (job control on: `kill %1` works)."""
    return subprocess.run(["bash", "-c", "set -em\n" + script], cwd=where, capture_output=True,
                          text=True, check=False, timeout=timeout_s)  # fmt: skip


@pytest.mark.slow
def test_record_analyse_and_replay_as_the_docs_show(tmp_path):
    (tmp_path / "config").symlink_to(ROOT / "config")
    readme = ROOT / "README.md"
    record = block_after(readme, "**Record.**")
    done = bash(record, tmp_path)
    assert done.returncode == 0, done.stderr
    (bag,) = [p for p in (tmp_path / "runs").iterdir() if p.is_dir()]
    analyse = block_after(readme, "**Analyse.**").replace("runs/<bag> [runs/<another bag> ...]",
                                                          f"runs/{bag.name}")  # fmt: skip
    done = bash(analyse, tmp_path)
    assert done.returncode == 0, done.stderr
    assert "m2 residual deflection" in done.stdout
    replay = block_after(ROOT / "docs" / "recording.md", "Nodes in realtime\nmode can consume it")
    replay = replay.replace("runs/<bag>", f"runs/{bag.name}")
    done = bash(replay.replace("runs/replayed/<new bag>", "runs/replayed/*"), tmp_path)
    assert done.returncode == 0, done.stderr
    assert "residual deflection" in done.stdout, done.stderr


def _set_parameter(node, executor, target: str, name: str, text: str) -> None:
    """``ros2 param set /target name text``, through the node's parameter service."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    client = node.create_client(SetParameters, f"{target}/set_parameters")
    assert client.wait_for_service(timeout_sec=60), target
    try:
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(text))
    except ValueError:
        value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=text)
    future = client.call_async(
        SetParameters.Request(parameters=[Parameter(name=name, value=value)])
    )
    executor.spin_until_future_complete(future, timeout_sec=60)
    assert future.result().results[0].successful, (target, name, future.result())


def _move_again(node, executor, shaped: list[float]) -> None:
    """``ros2 service call /trajectory/move``, asked until the move under way is over."""
    from std_srvs.srv import Trigger

    client = node.create_client(Trigger, "/trajectory/move")
    assert client.wait_for_service(timeout_sec=60)
    deadline = time.monotonic() + 120  # a generous bound on a hang only
    while True:
        future = client.call_async(Trigger.Request())
        executor.spin_until_future_complete(future, timeout_sec=60)
        answer = future.result()
        if answer.success:
            break
        assert "is under way" in answer.message and time.monotonic() < deadline, answer.message
        executor.spin_once(timeout_sec=0.5)
    del shaped[:]
    while not (shaped and shaped[-1] > 0.999):  # the move again: the shaped reference rises
        assert time.monotonic() < deadline, shaped[-3:]
        executor.spin_once(timeout_sec=0.1)


@pytest.mark.slow
def test_the_runtime_changes_of_the_front_page_act(tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from trajectory_msgs.msg import JointTrajectory

    readme = ROOT / "README.md"
    start = shell_commands(block_after(readme, "**Change a gain at runtime"))[0]
    changes = shell_commands(block_after(readme, "Once the first move is over"))
    argv = shlex.split(start.replace("--live ", "").replace("config/", f"{ROOT}/config/"))
    graph = subprocess.Popen(argv, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    context = Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("doc_runtime_check", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        shaped = []
        node.create_subscription(JointTrajectory, "/reference/shaped",
                                 lambda m: shaped.append(m.points[0].positions[0]), 10)  # fmt: skip
        for change in changes:
            if change.startswith("ros2 service call /trajectory/move "):
                _move_again(node, executor, shaped)
                continue
            _, _, _, target, name, text = change.split()
            _set_parameter(node, executor, target, name, text)
    finally:
        rclpy.shutdown(context=context)
        graph.send_signal(signal.SIGINT)
        out, _ = graph.communicate(timeout=60)
    assert graph.returncode == 130, out.decode()
