"""The launch files: what can be checked without ``launch`` and ``launch_ros`` (not on PyPI).

Each file compiles and is loaded with stand-ins for the few launch APIs it uses, which
record what the file asks for: its launch arguments, and for every node its package,
executable, arguments and params file. Every executable must be one that setup.py
installs, every default params file must exist, and the graph's command line that each
combination of ``record`` and ``live`` gives is run for real with a short scenario.
(test/nodes/test_install.py checks that colcon installs the files.)
"""

from __future__ import annotations

import ast
import importlib.util
import os
import re
import signal
import subprocess
import sys
import types
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml

from shaped_control.launch_rules import LaunchRuleError, end_launch

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "launch"
FILES = ("graph.launch.py", "nodes.launch.py")
#: Every shipped launch file: the package's own runs, and the shaper in front of a robot.
ALL_FILES = (*FILES, "command_shaper.launch.py")
ARGUMENTS = {"params_file", "mode", "record", "live"}


def executables() -> set[str]:
    tree = ast.parse((ROOT / "setup.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and node.targets[0].id == "EXECUTABLES":
            return set(ast.literal_eval(node.value))
    raise AssertionError("setup.py has no EXECUTABLES")


# -- stand-ins for launch and launch_ros, recording what the files ask for -----------------


@dataclass
class Recorded:
    """A constructor call of a launch entity: its positional and keyword arguments."""

    kind: str
    args: tuple[Any, ...]
    kwargs: dict[str, Any] = field(default_factory=dict)

    def perform(self, context: dict[str, str]) -> str:  # as a launch Substitution's
        return perform(self, context)


def _entity(kind: str) -> type:
    def record(self, *args: Any, **kwargs: Any) -> None:
        Recorded.__init__(self, kind, args, kwargs)

    return type(kind, (Recorded,), {"__init__": record})


class IfCondition(Recorded):
    def __init__(self, predicate: Any) -> None:
        super().__init__("IfCondition", (predicate,))

    def evaluate(self, context: dict[str, str]) -> bool:  # as launch's: 'true'/'1' or 'false'/'0'
        value = perform(self.args[0], context).lower()
        assert value in ("true", "false", "1", "0"), value
        return value in ("true", "1")


def perform(substitution: Any, context: dict[str, str]) -> str:
    """The text a substitution gives in ``context`` (launch argument values), as launch does."""
    if isinstance(substitution, str):
        return substitution
    if isinstance(substitution, list):
        return "".join(perform(part, context) for part in substitution)
    if substitution.kind == "LaunchConfiguration":
        return context[substitution.args[0]]
    if substitution.kind == "PathJoinSubstitution":
        return os.path.join(*(perform(part, context) for part in substitution.args[0]))
    if substitution.kind == "FindPackageShare":
        assert substitution.args[0] == "shaped_control"
        return str(ROOT)  # the source tree stands for share/shaped_control
    raise AssertionError(f"unknown substitution {substitution.kind}")


@contextmanager
def launch_stand_ins() -> Iterator[None]:
    names = {
        "launch": ["LaunchDescription", "LaunchContext"],
        "launch.actions": ["DeclareLaunchArgument", "OpaqueFunction", "Shutdown"],
        "launch.conditions": [],
        "launch.substitutions": ["LaunchConfiguration", "PathJoinSubstitution"],
        "launch_ros": [],
        "launch_ros.actions": ["Node"],
        "launch_ros.substitutions": ["FindPackageShare"],
    }
    saved = {name: sys.modules.get(name) for name in names}
    for name, kinds in names.items():
        module = types.ModuleType(name)
        for kind in kinds:
            setattr(module, kind, _entity(kind))
        sys.modules[name] = module
    sys.modules["launch.conditions"].IfCondition = IfCondition
    try:
        yield
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = module


def load(name: str) -> tuple[types.ModuleType, Recorded]:
    """The launch file as a module, and the LaunchDescription it generates."""
    with launch_stand_ins():
        spec = importlib.util.spec_from_file_location(name.replace(".", "_"), LAUNCH / name)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        description = module.generate_launch_description()
    assert description.kind == "LaunchDescription"
    return module, description


def declared(description: Recorded) -> dict[str, Recorded]:
    return {e.args[0]: e for e in description.args[0] if e.kind == "DeclareLaunchArgument"}


def defaults(description: Recorded) -> dict[str, str]:
    return {
        name: perform(e.kwargs["default_value"], {}) for name, e in declared(description).items()
    }


def nodes(description: Recorded, context: dict[str, str]) -> list[Recorded]:
    """The nodes the description starts for these launch argument values."""
    entities = []
    for entity in description.args[0]:
        if entity.kind == "OpaqueFunction":
            entities += entity.kwargs["function"](context)
        else:
            entities.append(entity)
    found = []
    for entity in entities:
        if entity.kind == "Node":
            condition = entity.kwargs.get("condition")
            if condition is None or condition.evaluate(context):
                found.append(entity)
    return found


def command(node: Recorded, context: dict[str, str]) -> list[str]:
    """The command line launch_ros gives the node: arguments, then the ROS arguments."""
    argv = [perform(a, context) for a in node.kwargs.get("arguments", [])]
    ros = [perform(a, context) for a in node.kwargs.get("ros_arguments", [])]
    argv += ["--ros-args", *ros] if ros else []
    for params in node.kwargs.get("parameters", []):
        argv += ["--ros-args", "--params-file", perform(params, context)]
    return argv


# -- the tests -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", FILES)
def test_the_launch_file_compiles_and_declares_the_arguments(name):
    compile((LAUNCH / name).read_text(encoding="utf-8"), name, "exec")
    _, description = load(name)
    assert declared(description).keys() >= ARGUMENTS
    values = defaults(description)
    assert Path(values["params_file"]).is_file(), values["params_file"]
    assert values["mode"] in declared(description)["mode"].kwargs["choices"]
    for flag in ("record", "live"):
        assert declared(description)[flag].kwargs["choices"] == ["true", "false"]


@pytest.mark.parametrize("name", FILES)
@pytest.mark.parametrize("record", ["true", "false"])
@pytest.mark.parametrize("live", ["true", "false"])
def test_every_node_is_an_installed_executable_of_this_package(name, record, live):
    _, description = load(name)
    context = {**defaults(description), "record": record, "live": live}
    started = nodes(description, context)
    assert started, "the launch file starts nothing"
    names = [node.kwargs["executable"] for node in started]
    assert set(names) <= executables(), names
    assert all(node.kwargs["package"] == "shaped_control" for node in started)
    assert "name" not in {k for node in started for k in node.kwargs}  # it would rename every node
    if name == "nodes.launch.py":
        loop = ["plant", "controller", "shaper", "trajectory"]
        assert sorted(names) == sorted(
            loop + ["recorder"] * (record == "true") + ["live"] * (live == "true")
        )
    else:
        argv = command(started[0], context)
        assert ("--record" in argv) == (record == "true") and ("--live" in argv) == (live == "true")


def test_every_launch_file_is_in_this_test_and_installed():
    assert {path.name for path in LAUNCH.glob("*.launch.py")} == set(ALL_FILES)


def test_the_default_params_file_is_one_that_colcon_installs():
    setup = (ROOT / "setup.py").read_text(encoding="utf-8")
    assert 'glob("config/*.yaml")' in setup and 'glob("launch/*.launch.py")' in setup
    for name in FILES:
        _, description = load(name)
        assert Path(defaults(description)["params_file"]).parent == ROOT / "config"


@pytest.mark.ros
@pytest.mark.parametrize(("record", "live"), [("true", "true"), ("false", "false")])
def test_the_graph_command_of_graph_launch_runs(tmp_path, record, live):
    _, description = load("graph.launch.py")
    params = tmp_path / "short.yaml"
    trajectory = {
        "start_delay_s": 0.1,
        "ramp_s": 0.3,
        "wait_s": 0.5,
        "return_s": 0.3,
        "hold_s": 0.3,
    }
    sections = {"trajectory": trajectory, "plant": {"duration_s": 1.0}}
    params.write_text(yaml.safe_dump({n: {"ros__parameters": v} for n, v in sections.items()}))
    context = {**defaults(description), "params_file": str(params), "record": record, "live": live}
    context |= {"output_dir": str(tmp_path / "runs"), "live_port": "0"}
    (graph,) = nodes(description, context)
    argv = [sys.executable, "-m", "shaped_control.nodes.graph", *command(graph, context)]
    done = subprocess.run(
        argv, capture_output=True, text=True, timeout=120, check=False, cwd=tmp_path
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert re.match(r"\d+ steps to t=", done.stdout), done.stdout
    assert ("live view: ws://localhost:" in done.stderr) == (live == "true"), done.stderr
    bags = list((tmp_path / "runs").glob("*/metadata.yaml"))
    assert len(bags) == (record == "true")


@pytest.mark.parametrize("name", ALL_FILES)
def test_a_params_file_that_is_not_a_file_stops_the_launch_before_any_node(tmp_path, name):
    """launch_ros would drop it with a warning and run the defaults: the file refuses it."""
    _, description = load(name)
    for path in (tmp_path / "pid_zv.yml", tmp_path):  # a typo, a directory
        context = {**defaults(description), "params_file": str(path)}
        with pytest.raises(
            LaunchRuleError, match=re.escape(f"params_file:={str(path)!r} cannot be read")
        ):
            nodes(description, context)


@pytest.mark.parametrize("name", ALL_FILES)
def test_every_process_ends_the_launch_and_a_failed_one_fails_it(name):
    """launch exits 1 when an exit handler raises (launch_service.py), else a Shutdown."""
    _, description = load(name)
    context = {**defaults(description), "record": "true", "live": "true"}
    started = nodes(description, context)
    assert started and all(node.kwargs.get("on_exit") is end_launch for node in started)
    with launch_stand_ins():
        (done,) = end_launch(Exited("graph-1", 0), types.SimpleNamespace(is_shutdown=False))
        assert done.kind == "Shutdown" and done.kwargs["reason"] == "graph-1 ended (status 0)"
        with pytest.raises(LaunchRuleError, match="graph-1 exited with status 2: the run failed"):
            end_launch(Exited("graph-1", 2), types.SimpleNamespace(is_shutdown=False))
        # stopped by the launch's own SIGINT (Ctrl-C, another node's end): no failure
        (done,) = end_launch(Exited("recorder-5", 130), types.SimpleNamespace(is_shutdown=True))
        assert done.kind == "Shutdown"


@dataclass
class Exited:
    """launch's ProcessExited event, as the exit handler reads it."""

    process_name: str
    returncode: int


def short_params(path: Path, **plant: float) -> Path:
    """A params file of a short scenario (about 2 s of sim time) with ``plant`` values."""
    trajectory = {"start_delay_s": 0.1, "ramp_s": 0.3, "wait_s": 0.5, "return_s": 0.3}
    sections = {"trajectory": {**trajectory, "hold_s": 0.3}, "plant": plant}
    path.write_text(yaml.safe_dump({n: {"ros__parameters": v} for n, v in sections.items()}))
    return path


@pytest.mark.ros
def test_separate_lockstep_nodes_end_by_the_rule_of_the_composed_graph(tmp_path):
    """duration_s 0: the run ends when the trajectory is done and the plant has settled."""
    _, description = load("nodes.launch.py")
    params = short_params(tmp_path / "short.yaml", duration_s=0.0)
    context = {**defaults(description), "params_file": str(params)}
    started = {node.kwargs["executable"]: node for node in nodes(description, context)}
    processes = {
        name: subprocess.Popen(
            [sys.executable, "-m", f"shaped_control.nodes.{name}", *command(node, context)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=tmp_path,
        )
        for name, node in started.items()
    }
    try:
        plant_log, _ = processes["plant"].communicate(timeout=180)
        assert processes["plant"].returncode == 0, plant_log
        for name, process in processes.items():  # what launch's Shutdown does to the others
            if name != "plant":
                process.send_signal(signal.SIGINT)
                assert process.wait(timeout=60) == 0, process.communicate()[0]
    finally:
        for process in processes.values():
            process.kill()
    argv = [sys.executable, "-m", "shaped_control.nodes.graph", "--ros-args", "--params-file"]
    graph = subprocess.run(
        [*argv, str(params)], capture_output=True, text=True, timeout=120, check=False
    )
    assert graph.returncode == 0, graph.stderr
    composed = re.match(r"(\d+ steps to t=[\d.]+ s)", graph.stdout)
    assert composed, graph.stdout
    assert f"the run is over: {composed.group(1)}" in plant_log, (composed.group(1), plant_log)
