"""The composed graph reads its configuration as the simulator does (issue 7, defects 2 and 3)."""

from __future__ import annotations

import pytest
from node_helpers import SHORT_TRAJECTORY

from shaped_control.bag.analysis import load_run
from shaped_control.core.metrics import compute_metrics
from shaped_control.nodes.graph import Graph

pytestmark = pytest.mark.ros


def test_graph_takes_a_yaml_1_2_float_on_the_command_line(capfd):
    # `-p shaper:wn_rad_s:=1e1` was refused ("is not a number") while simulate took it
    args = ["--ros-args", "-p", "shaper:wn_rad_s:=1e1", "-p", "controller:kp:=2.5e2"]
    with Graph(args=args) as graph:
        assert graph.config.values["shaper"]["wn_rad_s"] == 10.0
        assert graph.shaper.parameters.values["wn_rad_s"] == 10.0
        assert graph.controller.parameters.values["kp"] == 250.0
        assert graph.shaper.get_parameter("wn_rad_s").value == 10.0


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
        result = graph.run(wall_timeout_s=120.0)
    assert result.finished
    live = compute_metrics(result.signals())
    recorded = load_run(tmp_path / "bag")
    assert result.signals().umax_n == recorded.signals.umax_n == 20.0
    assert live.effort.saturated_fraction > 0.0
    assert compute_metrics(recorded.signals).effort.saturated_fraction == pytest.approx(
        live.effort.saturated_fraction
    )
