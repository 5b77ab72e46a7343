"""A run moves again: ~/move on the trajectory node, after a gain changed at runtime.

Lockstep, the graph composed in one process; a client node calls the services over DDS as
``ros2 param set`` and ``ros2 service call`` do. Steps are counted, never wall time.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from node_helpers import SHORT_TRAJECTORY, WAIT_S, call
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from shaped_control.nodes.graph import Graph

pytestmark = pytest.mark.ros

#: Steps of one move of SHORT_TRAJECTORY (2.6 s at 1 kHz), and a settling margin after it.
MOVE_STEPS = 2600
MARGIN_STEPS = 400


def spin_to_step(graph: Graph, step: int) -> None:
    deadline = time.monotonic() + WAIT_S
    while graph.plant.step_index < step:
        assert time.monotonic() < deadline, f"stuck at step {graph.plant.step_index}"
        graph.spin_once(0.01)


def window(graph: Graph, first: int, steps: int) -> np.ndarray:
    """The plant's rows (t_ns, x1, v1, x2, v2, u, command) of steps first .. first+steps."""
    history = np.array(graph.plant.history, dtype=float)
    index = np.searchsorted(history[:, 0], first * 1_000_000)
    return history[index : index + steps]


def test_move_runs_the_reference_again_and_a_new_kp_acts_on_it():
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 60.0}}
    with Graph(values=values) as graph:
        user = graph.process.add(Node("user", context=graph.context))
        move = user.create_client(Trigger, "/trajectory/move")
        tune = user.create_client(SetParameters, "/controller/set_parameters")
        graph.start()
        spin_to_step(graph, 500)
        early = call(graph, move, Trigger.Request())
        assert not early.success and "is under way: it ends in" in early.message, early.message
        spin_to_step(graph, MOVE_STEPS + MARGIN_STEPS)
        kp = Parameter("kp", value=900.0).to_parameter_msg()
        assert call(graph, tune, SetParameters.Request(parameters=[kp])).results[0].successful
        asked = call(graph, move, Trigger.Request())
        assert asked.success and asked.message == "move 2 starts at the next tick", asked.message
        start = graph.plant.step_index
        spin_to_step(graph, start + MOVE_STEPS + MARGIN_STEPS)
        assert graph.trajectory.moves == 2
        first, second = window(graph, 0, MOVE_STEPS), window(graph, start, MOVE_STEPS)
        raw = np.array(graph.shaper.history, dtype=float)[:, 1]  # one row per step from t=0
    rises = [int(np.argmax(raw > 0.0)), start + int(np.argmax(raw[start:] > 0.0))]
    origin = rises[1] - rises[0]  # the step the second move's t=0 fell on
    assert start <= origin <= start + 5, (start, origin)  # at the next tick or so
    np.testing.assert_allclose(raw[origin : origin + MOVE_STEPS], raw[:MOVE_STEPS], atol=1e-12)
    peak_first, peak_second = (np.abs(rows[:, 5]).max() for rows in (first, second))
    assert peak_second > 1.5 * peak_first, (peak_first, peak_second)  # kp 238 -> 900 acts
