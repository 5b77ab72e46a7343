"""The mujoco_plant node's JointTrajectory input over DDS: followed as a JTC would, lockstep
and realtime, with its /diagnostics."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from shaped_control.nodes.mujoco_plant import MujocoPlantNode
from shaped_control.nodes.mujoco_run import Sender, run_trajectories
from shaped_control.nodes.mujoco_run import joint_trajectory as trajectory
from shaped_control.nodes.params import values_as_overrides
from shaped_control.nodes.qos import DIAGNOSTICS_QOS
from shaped_control.nodes.spin import RosProcess

pytestmark = pytest.mark.ros


class Listener(Node):
    """Keeps every /diagnostics message."""

    def __init__(self, into: list[DiagnosticArray], **kwargs: Any) -> None:
        super().__init__("diagnostics_listener", **kwargs)
        self.create_subscription(DiagnosticArray, "/diagnostics", into.append, DIAGNOSTICS_QOS)


CRANE = ["trolley", "hoist"]  # the joints the crane's two servos drive
REPLACED = [
    (0.0, trajectory(CRANE, 0.0, [(2.0, [0.5, 1.0])])),  # now: to 0.5 m by t = 2 s
    (0.6, trajectory(CRANE, 1.0, [(1.0, [-0.2, 1.0])])),  # at 0.6 s, from t = 1 s: -0.2 m
    (0.7, trajectory(CRANE, 0.1, [(0.2, [0.3, 1.0])])),  # every point in the past: refused
]


def test_a_new_trajectory_replaces_the_running_one_bit_for_bit_in_lockstep():
    plant = {"duration_s": 4.0, "goal_tolerance": 0.005}  # the swing moves the servo by 2 mm
    first = run_trajectories(plant, REPLACED)
    second = run_trajectories(plant, REPLACED)
    assert first.run.steps == second.run.steps == 4000
    assert np.array_equal(first.run.history, second.run.history)
    trolley = first.run.column("position", "trolley")
    t_s = first.run.history[:, 0]
    assert trolley[t_s <= 1.0].max() < 0.3  # the first was followed up to the replacement
    assert trolley.max() < 0.35  # ... and never to its 0.5 m
    status = first.status
    assert status["trajectories"] == 2 and status["dropped_trajectories"] == 1
    assert status["trajectory_ended"] and status["at_goal"], status  # at -0.2 m, 5 mm
    assert abs(trolley[-1] + 0.2) < 0.005
    assert first.payload.shape == (4000, 3) and np.isfinite(first.payload).all()


def test_realtime_follows_a_trajectory_and_publishes_diagnostics():
    process = RosProcess(["realtime_trajectory"])
    received: list[DiagnosticArray] = []
    try:
        given = {"mode": "realtime", "input": "joint_trajectory"}
        node = process.add(MujocoPlantNode(
            context=process.context, parameter_overrides=values_as_overrides(given),
            record_history=True,
        ))  # fmt: skip
        sender = process.add(Sender(
            "/mujoco_plant/joint_trajectory",
            [(0.0, trajectory(CRANE, 0.0, [(0.2, [0.05, 1.0])]))], context=process.context,
        ))  # fmt: skip
        process.add(Listener(received, context=process.context))
        deadline = time.monotonic() + 30.0
        process.spin(lambda: sender.matched or time.monotonic() > deadline)
        sender.send_due(0.0)
        process.spin(
            lambda: (node.step_index >= 600 and len(received) >= 1) or time.monotonic() > deadline
        )
    finally:
        process.close()
    assert node.trajectory is not None and node.trajectory.received == 1
    history = np.array(node.history)
    assert np.all(np.diff(history[:, 0]) > 0)  # stamped by the wall clock, increasing
    assert history[-1, 1] > 0.03  # the trolley went toward the trajectory's 0.05 m
    values = {kv.key: kv.value for kv in received[-1].status[0].values}
    assert values["input"] == "joint_trajectory" and int(values["steps"]) > 0
    assert {"late_ticks", "missed_ticks", "max_lateness_s", "dropped_wrong_length"} <= set(values)
    assert received[-1].status[0].name == "mujoco_plant: status"
