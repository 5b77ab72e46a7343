"""Parameters from params files and the command line: one table, integers for floats, errors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
from node_helpers import WAIT_S, write_params
from rcl_interfaces.msg import ParameterType
from rclpy.context import Context
from rclpy.parameter import Parameter

from shaped_control.config import load_params_file
from shaped_control.core.errors import ConfigError
from shaped_control.core.parameters import node_parameters, resolve
from shaped_control.nodes.controller import ControllerNode
from shaped_control.nodes.plant import PlantNode
from shaped_control.nodes.shaper import ShaperNode
from shaped_control.nodes.trajectory import TrajectoryNode

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"
#: The executables run this checkout's code, not whichever one the venv has installed.
PYTHONPATH = [path for path in os.environ.get("PYTHONPATH", "").split(os.pathsep) if path]
NODE_CLASSES = {
    "trajectory": TrajectoryNode,
    "shaper": ShaperNode,
    "controller": ControllerNode,
    "plant": PlantNode,
}


def make_node(role: str, *ros_args: str):
    """A node of ``role`` in a context of its own, built from ``--ros-args ...``."""
    context = Context()
    rclpy.init(args=["test", "--ros-args", *ros_args], context=context)
    try:
        return NODE_CLASSES[role](context=context), context
    except BaseException:
        rclpy.try_shutdown(context=context)
        raise


@pytest.mark.parametrize("params_file", sorted(CONFIG.glob("*.yaml")), ids=lambda p: p.stem)
@pytest.mark.parametrize("role", sorted(NODE_CLASSES))
def test_scenario_file_configures_a_single_node_as_the_core_reads_it(params_file, role):
    expected = resolve(load_params_file(params_file))[role]
    node, context = make_node(role, "--params-file", str(params_file))
    try:
        assert node.parameters.values == expected
        assert {spec.name for spec in node_parameters(role)} <= set(node._parameters)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_integers_for_float_parameters_are_stored_as_floats(tmp_path):
    params = write_params(
        tmp_path / "ints.yaml", {"controller": {"kp": 5, "smc_m1_bounds_kg": [2, 8]}}
    )
    node, context = make_node("controller", "--params-file", str(params), "-p", "kd:=3")
    try:
        assert node.parameters.values["kp"] == 5.0
        assert node.get_parameter("kp").type_ is Parameter.Type.DOUBLE
        assert node.get_parameter("kd").value == 3.0
        assert node.get_parameter("smc_m1_bounds_kg").type_ is Parameter.Type.DOUBLE_ARRAY
        assert node.controller.gains.kp == 5.0
        result = node.set_parameters([Parameter("ki", value=7)])[0]
        assert result.successful
        assert node.get_parameter("ki").type_ is Parameter.Type.DOUBLE
        assert node.controller.gains.ki == 7.0
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_bad_value_at_start_up_is_a_config_error():
    with pytest.raises(ConfigError, match=r"controller.kp='fast' is not a number"):
        make_node("controller", "-p", "kp:=fast")


def run_node_executable(
    node: str, ros_arguments: list[str], cwd: Path
) -> subprocess.CompletedProcess[str]:
    """Run ``python -m shaped_control.nodes.<node> --ros-args ...`` to its end."""
    return subprocess.run(
        [sys.executable, "-m", f"shaped_control.nodes.{node}", "--ros-args", *ros_arguments],
        capture_output=True,
        text=True,
        timeout=WAIT_S,
        check=False,
        cwd=cwd,
        env={**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), *PYTHONPATH])},
    )


@pytest.mark.parametrize(
    ("node", "argument", "message"),
    [
        ("shaper", "zeta:=2.0", "error: shaper.zeta=2.0 is out of range"),
        ("controller", "kp:=fast", "error: controller.kp='fast' is not a number"),
        ("plant", "m1_kg:=-1", "error: plant.m1_kg=-1.0 is out of range"),
    ],
)
@pytest.mark.slow
def test_executable_refuses_a_bad_value_with_a_readable_error(node, argument, message, tmp_path):
    done = run_node_executable(node, ["-p", argument], tmp_path)
    assert done.returncode == 2
    assert message in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize(
    ("value", "accepted"), [(3, True), (3.0, True), (2.5, False), ("3", False), (True, False)]
)
def test_an_integer_parameter_takes_integral_values_only_as_the_table_coerces(value, accepted):
    node, context = make_node("shaper", "-p", "type:=zvdn")
    try:
        result = node.set_parameters([Parameter("order", value=value)])[0]
        assert result.successful is accepted, result.reason
        stored = node.get_parameter("order")
        assert stored.type_ is Parameter.Type.INTEGER
        assert node.describe_parameter("order").type == ParameterType.PARAMETER_INTEGER
        assert node.parameters.values["order"] == (3 if accepted else 2)
        if not accepted:
            assert result.reason == f"shaper.order={value!r} is not an integer"
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_an_integral_float_for_an_integer_at_start_up_is_stored_as_an_integer():
    node, context = make_node("shaper", "-p", "order:=4.0")
    try:
        assert node.get_parameter("order").type_ is Parameter.Type.INTEGER
        assert node.parameters.values["order"] == 4
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    with pytest.raises(ConfigError, match=r"shaper.order=4.5 is not an integer"):
        make_node("shaper", "-p", "order:=4.5")


@pytest.mark.parametrize(
    ("role", "name", "value", "reason"),
    [
        ("shaper", "wn_rad_s", 1e-6, "the zv shaper for wn_rad_s=1e-06 lasts 3.146e+06 s"),
        ("shaper", "order", 20, "samples of control_period_s=0.001: at most 100000"),
        ("trajectory", "wait_s", 3600.0, "the trajectory lasts 3605.5 s"),
    ],
)
def test_a_runtime_change_that_would_cost_too_much_is_refused_with_the_reason(
    role, name, value, reason
):
    # before: /shaper wn_rad_s = 1e-6 was accepted, and the history it allocated killed the graph
    extra = ["-p", "type:=zvdn", "-p", "wn_rad_s:=0.5"] if name == "order" else []
    node, context = make_node(role, *extra)
    try:
        before = dict(node.parameters.values)
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful
        assert reason in result.reason
        assert node.parameters.values == before
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


@pytest.mark.parametrize(
    ("node", "arguments", "message"),
    [
        ("controller", ["-p", "use_sim_time:='yes'"], "use_sim_time='yes' is not a boolean"),
        ("shaper", ["-p", "wn_rad_s:=1e-6"], "error: the zv shaper for wn_rad_s=1e-06"),
        ("plant", ["-p", "smc_m1_bounds_kg:=[2, 8.0]"], "mixes int and float in the list"),
        ("shaper", ["-p", "wn_rad:=9.0"], "shaper.wn_rad is not a parameter of shaper"),
    ],
)
@pytest.mark.slow
def test_executable_refuses_what_rcl_or_the_run_cannot_take_in_one_line(
    node, arguments, message, tmp_path
):
    done = run_node_executable(node, arguments, tmp_path)
    assert done.returncode == 2
    assert message in done.stderr
    assert done.stderr.startswith("error: ") and done.stderr.count("\n") == 1, done.stderr
    if node == "shaper" and "wn_rad:" in arguments[1]:
        assert done.stderr.rstrip().endswith("did you mean wn_rad_s?")
