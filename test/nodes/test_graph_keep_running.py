"""``keep_running`` holds a bounded history: an unbounded run's memory stays flat."""

from __future__ import annotations

import numpy as np
import pytest
from node_helpers import WAIT_S, stop_when

from shaped_control.nodes import graph as graph_module
from shaped_control.nodes.graph import Graph, summary

pytestmark = pytest.mark.ros


def test_keep_running_keeps_the_last_steps_and_the_summary_says_so(monkeypatch, capfd):
    monkeypatch.setattr(graph_module, "KEPT_STEPS", 500)
    with Graph() as graph:
        # past 1,000 steps, however loaded the machine: stopped by steps, not by wall time
        stop = stop_when(lambda: graph.plant.step_index >= 1500)
        result = graph.run(keep_running=True, stop=stop, wall_timeout_s=WAIT_S)
        stop.set()
        steps = graph.plant.step_index
        assert len(graph.plant.history) == 500 and len(graph.shaper.history) == 501
        line = summary(graph, result)
    capfd.readouterr()
    assert steps >= 1500, f"stopped after {steps} steps"
    assert len(result.t_s) == 500 and result.whole_run == (steps, 0.0)
    # the rows are the last 500 steps, each with its references
    np.testing.assert_array_equal(result.t_s, np.arange(steps - 500, steps) / 1000)
    assert not np.isnan(result.raw_pos).any()
    assert line.startswith(f"{steps} steps to t={(steps - 1) / 1000:.3f} s in "), line
    assert "over the last 500 steps: peak |u| = " in line
