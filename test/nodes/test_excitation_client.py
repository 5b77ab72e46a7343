"""The commissioning client over DDS, against a fake robot: what reaches the command topic.

The fake robot publishes /joint_states on a wall timer with stamps of its own clock
(10 ms a tick); the client answers each one (Float64MultiArray) or sends one trajectory
per plan (JointTrajectory). The recorder's bag holds the command topic: every command in
it is checked against the limits, and the other joints are held where they were.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState

from shaped_control.bag.reader import open_bag
from shaped_control.core.errors import ConfigError
from shaped_control.core.excitation import JointCommand, JointLimits, excitation_plan
from shaped_control.nodes.excitation_client import TRAJECTORY_LEAD_S, RobotSession
from shaped_control.nodes.mujoco_messages import read_commands
from shaped_control.nodes.trajectory_cdr import decode_trajectory

pytestmark = pytest.mark.ros

DT_S = 0.01
LIMITS = JointLimits(-0.5, 1.0, 0.8, 2.0)
HELD = {"base": 0.25, "arm": 0.3, "wrist": -1.5}


class FakeRobot(Node):
    """Publishes the joints of HELD (``arm`` where the last command put it) every tick."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("fake_robot", **kwargs)
        self.tick = 0
        self._publisher = self.create_publisher(JointState, "/joint_states", 10)
        self.create_timer(0.002, self._publish)

    def _publish(self) -> None:
        self.tick += 1
        message = JointState(name=list(HELD), position=list(HELD.values()))
        message.velocity = message.effort = [0.0] * len(HELD)
        stamp_ns = self.tick * round(DT_S * 1e9)
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 10**9)
        self._publisher.publish(message)


def session(interface: str, joints: tuple[str, ...]) -> RobotSession:
    spec = JointCommand("arm", joints, interface, "ctrl", "/joint_states", DT_S)
    robot = RobotSession(spec, timeout_s=20.0)
    robot.process.add(FakeRobot(context=robot.process.context))
    return robot


def test_float64_commands_stay_within_the_limits_and_hold_the_other_joints(tmp_path):
    robot = session("commands", ("base", "arm"))
    try:
        start = robot.start_positions()["arm"]
        plan = excitation_plan(start, LIMITS, DT_S, 0.4, 0.5)
        run = robot.run(plan.positions(), tmp_path / "bag")
    finally:
        robot.close()
    rows = np.array([read_commands(m.data) for m in open_bag(run.bag).messages(["/ctrl/commands"])])
    assert len(rows) == plan.length  # one command per joint state, the samples in order
    assert np.all(rows[:, 0] == HELD["base"])
    arm = rows[:, 1]
    assert arm.min() >= LIMITS.low and arm.max() <= LIMITS.high
    assert np.max(np.abs(np.diff(arm))) / DT_S <= LIMITS.max_velocity
    assert np.max(np.abs(np.diff(arm, 2))) / DT_S**2 <= LIMITS.max_acceleration * (1 + 1e-9)
    np.testing.assert_array_equal(arm, plan.positions())


def test_a_joint_trajectory_carries_the_plan_within_the_limits(tmp_path):
    robot = session("joint_trajectory", ("arm", "wrist"))
    try:
        plan = excitation_plan(robot.start_positions()["arm"], LIMITS, DT_S, 0.5, 0.3)
        run = robot.run(plan.positions(), tmp_path / "bag")
    finally:
        robot.close()
    (message,) = open_bag(run.bag).messages(["/ctrl/joint_trajectory"])
    fields = decode_trajectory(message.data, 100_000)
    # stamped ahead of the robot's clock, at the plan's first sample
    assert fields.stamp_ns == round(run.start_s * 1e9) and fields.joint_names == ["arm", "wrist"]
    assert fields.stamp_ns >= round(TRAJECTORY_LEAD_S * 1e9)
    times_ns, positions, velocities, _ = fields.points
    t_s = np.array(times_ns) / 1e9
    assert np.all(np.diff(t_s) > 0) and t_s[0] > 0
    assert np.all(positions[:, 1] == HELD["wrist"])
    assert positions[:, 0].min() >= LIMITS.low and positions[:, 0].max() <= LIMITS.high
    assert np.max(np.abs(velocities[:, 0])) <= LIMITS.max_velocity
    k = np.arange(plan.length)
    linear = np.interp(
        k * DT_S, np.concatenate(([0.0], t_s)), [plan.positions()[0], *positions[:, 0]]
    )
    np.testing.assert_allclose(linear, plan.positions(), rtol=0, atol=1e-12)


def test_a_joint_the_states_do_not_carry_is_refused_before_anything_is_sent():
    robot = session("commands", ("arm", "gripper"))
    try:
        with pytest.raises(ConfigError, match="joint 'gripper' is not in /joint_states"):
            robot.start_positions()
        assert robot.client.sent == 0
    finally:
        robot.close()
