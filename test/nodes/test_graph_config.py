"""The composed graph reads its configuration as the simulator does (issue 7, defects 2 and 3)."""

from __future__ import annotations

import pytest
from node_helpers import SHORT_TRAJECTORY, WAIT_S

from shaped_control.bag.analysis import load_run
from shaped_control.core.errors import ConfigError
from shaped_control.core.metrics import compute_metrics
from shaped_control.nodes.graph import Graph
from shaped_control.nodes.graph import main as graph_main

pytestmark = pytest.mark.ros


def test_graph_takes_a_yaml_1_2_float_on_the_command_line(capfd):
    # `-p shaper:wn_rad_s:=1e1` was refused ("is not a number") while simulate took it
    args = ["--ros-args", "-p", "shaper:wn_rad_s:=1e1", "-p", "controller:kp:=2.5e2"]
    with Graph(args=args) as graph:
        assert graph.config.values["shaper"]["wn_rad_s"] == 10.0
        assert graph.shaper.parameters.values["wn_rad_s"] == 10.0
        assert graph.controller.parameters.values["kp"] == 250.0
        assert graph.shaper.get_parameter("wn_rad_s").value == 10.0


@pytest.mark.slow
def test_live_and_bag_metrics_use_the_same_tighter_plant_limit(tmp_path, capfd):
    # the plant's limit (20 N) is tighter than the controller's (75 N): both views use 20 N
    values = {
        "trajectory": SHORT_TRAJECTORY,
        "controller": {"type": "smc", "umax_n": 75.0},
        "plant": {"umax_n": 20.0},
    }
    recorder = {"output_dir": str(tmp_path), "run_name": "bag"}
    with Graph(values=values, recorder=recorder) as graph:
        assert graph.scenario.umax_n == 20.0
        result = graph.run(wall_timeout_s=WAIT_S)
    assert result.finished
    live = compute_metrics(result.signals())
    recorded = load_run(tmp_path / "bag")
    assert result.signals().umax_n == recorded.signals.umax_n == 20.0
    assert live.effort.saturated_fraction > 0.0
    assert compute_metrics(recorded.signals).effort.saturated_fraction == pytest.approx(
        live.effort.saturated_fraction
    )


@pytest.mark.parametrize(
    "args",
    [
        ["--ros-args", "-p", "kpp:=5.0"],
        ["--ros-args", "--params-file", "WILDCARD_FILE"],
    ],
    ids=["-p", "/** section"],
)
def test_graph_refuses_a_wildcard_name_no_node_has(args, tmp_path):
    # before: the graph ran the defaults and exited 0, while a single node refused the typo
    wildcard = tmp_path / "w.yaml"
    wildcard.write_text("/**:\n  ros__parameters: {kpp: 5.0, use_sim_time: false}\n")
    args = [str(wildcard) if arg == "WILDCARD_FILE" else arg for arg in args]
    with pytest.raises(
        ConfigError, match=r"no node of the graph has a parameter kpp; did you mean kp\?"
    ):
        Graph(args=args)


def test_graph_executable_refuses_a_tiny_wn_and_warns_of_a_long_shaper(tmp_path, capfd):
    assert graph_main(["graph", "--ros-args", "-p", "shaper:wn_rad_s:=1e-6"]) == 2
    err = capfd.readouterr().err
    assert err.startswith("error: the zv shaper for wn_rad_s=1e-06") and err.count("\n") == 1
    values = {"shaper": {"type": "zvd"}, "trajectory": {**SHORT_TRAJECTORY, "wait_s": 0.6111}}
    with Graph(values=values) as graph:
        assert graph.config.warnings
    assert "warning: the zvd shaper lasts 0.629 s, longer than the wait" in capfd.readouterr().err
