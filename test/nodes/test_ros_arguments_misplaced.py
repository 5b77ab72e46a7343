"""ROS arguments in the wrong place or form are one line saying the right one (issue 22, sec. 3)."""

from __future__ import annotations

import pytest

from shaped_control.nodes.controller import main as controller_main
from shaped_control.nodes.graph import main as graph_main

pytestmark = pytest.mark.ros


def _one_line(capfd) -> str:
    err = capfd.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def test_a_dotted_node_parameter_suggests_the_namespaced_form(capfd):
    # before: "no node of the graph has a parameter controller.kp; did you mean control_period_s?"
    assert graph_main(["graph", "--ros-args", "-p", "controller.kp:=300"]) == 2
    line = _one_line(capfd)
    assert "did you mean -p controller:kp:=300?" in line and "control_period_s" not in line


def test_a_dotted_name_that_is_no_parameter_of_ours_keeps_the_wildcard_reading(capfd):
    assert graph_main(["graph", "--ros-args", "-p", "pid.kp:=300"]) == 2
    assert "no node of the graph has a parameter pid.kp" in _one_line(capfd)


@pytest.mark.parametrize(
    "before",
    [["--params-file", "scenario.yaml"], ["-p", "kp:=300"], ["-r", "__node:=other"]],
    ids=["--params-file", "-p", "-r"],
)
@pytest.mark.parametrize("main", [graph_main, controller_main], ids=["graph", "controller"])
def test_a_ros_argument_before_ros_args_says_where_it_belongs(capfd, main, before):
    name = "graph" if main is graph_main else "controller"
    assert main([name, *before]) == 2
    line = _one_line(capfd)
    assert f"{' '.join(before)} is a ROS argument: put it after --ros-args" in line
