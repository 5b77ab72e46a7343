"""The mujoco_plant node's JointTrajectory input: the built-in follower and its parameters.

With ``input: joint_trajectory`` the plant takes ``trajectory_msgs/JointTrajectory`` on
``~/joint_trajectory`` and tracks it the way a JointTrajectoryController does
(physics/follower): interpolated by the controller's rules, a header stamp of zero meaning
"now", a new trajectory replacing the running one from the measured state with the points
in the past dropped, a trajectory whose points are all in the past refused. With effort
commands (motors) each actuated joint has a PID on effort (``kp``, ``ki``, ``kd``,
``effort_limit``, one value per actuator); with position commands (servos) the desired
position is the servo's setpoint, as the controller with a position interface sends it.
The trajectory names the joints the actuators drive, each once.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from shaped_control.core.errors import ConfigError
from shaped_control.core.jtc_interpolation import JointSamples
from shaped_control.core.parameters import NodeValues, ParamSpec
from shaped_control.core.trajectory_shaping import read_trajectory
from shaped_control.nodes.trajectory_cdr import MalformedBytesError, decode_trajectory
from shaped_control.physics.follower import PidGains, TrajectoryFollower
from shaped_control.physics.mujoco_plant import CommandInterface, MujocoPlant

NODE = "mujoco_plant"
#: Most points of one trajectory the plant takes (the command shaper's default bound).
MAX_POINTS = 100_000
NS_PER_S = 1_000_000_000


def plant_spec(name: str, default: Any, description: str, **kw: Any) -> ParamSpec:
    """One parameter of the mujoco_plant node."""
    return ParamSpec(node=NODE, name=name, default=default, description=description, **kw)


#: The follower's parameters (read when ``input`` is joint_trajectory).
FOLLOWER_PARAMETERS = (
    plant_spec("kp", "", "Follower: proportional gain per actuator, comma-separated (effort).",
          read_only=True),
    plant_spec("ki", "", "Follower: integral gain per actuator ('' for none).", read_only=True),
    plant_spec("kd", "", "Follower: gain on the velocity error per actuator ('' for none).",
          read_only=True),
    plant_spec("effort_limit", "", "Follower: effort clip per actuator ('' for none).",
          read_only=True),
    plant_spec("goal_tolerance", 0.001, "Follower: largest final position error that is the goal.",
          unit="rad or m", low=0.0, high=1e3),
)  # fmt: skip


def gains_of(values: NodeValues, count: int) -> list[PidGains]:
    """One PidGains per actuator from ``kp``, ``ki``, ``kd``, ``effort_limit``; ConfigError."""
    rows = {}
    for name, absent in (("kp", None), ("ki", 0.0), ("kd", 0.0), ("effort_limit", math.inf)):
        text = str(values[name])
        items = [item.strip() for item in text.split(",") if item.strip()]
        if not items and absent is not None:
            rows[name] = [absent] * count
            continue
        try:
            numbers = [float(item) for item in items]
        except ValueError:
            numbers = []
        if len(numbers) != count or not all(math.isfinite(v) and v >= 0.0 for v in numbers):
            raise ConfigError(
                f"{NODE}.{name}={text!r} is invalid: expected {count} finite values >= 0, "
                "comma-separated, one per actuator"
            )
        rows[name] = numbers
    return [
        PidGains(kp, kd, ki, limit)
        for kp, ki, kd, limit in zip(
            rows["kp"], rows["ki"], rows["kd"], rows["effort_limit"], strict=True
        )
    ]


def build_follower(values: NodeValues, plant: MujocoPlant) -> TrajectoryFollower:
    """The follower of the node's values for ``plant``'s actuators; ConfigError why not."""
    count = len(plant.actuator_names)
    effort = CommandInterface(values["command_interface"]) is CommandInterface.EFFORT
    # a servo takes the desired position: the gains are not used
    gains = gains_of(values, count) if effort else [PidGains(0.0, 0.0)] * count
    return TrajectoryFollower(gains, float(values["control_period_s"]))


class TrajectoryInput:
    """Trajectories in (CDR bytes), the follower's command out, the goal judged."""

    def __init__(self, values: NodeValues, plant: MujocoPlant) -> None:
        self.follower = build_follower(values, plant)
        self.plant = plant
        self.joints = plant.actuated_joints
        self.effort = CommandInterface(values["command_interface"]) is CommandInterface.EFFORT
        self.tolerance = float(values["goal_tolerance"])
        self.received = 0
        self.dropped_points = 0
        position, _ = plant.actuated()
        self.follower.set_trajectory([0.0], position[None, :])  # hold where it starts

    def take(self, data: bytes, now_ns: int) -> None:
        """Follow the JointTrajectory in ``data`` from ``now_ns``; ConfigError if refused."""
        try:
            fields = decode_trajectory(data, MAX_POINTS)
        except MalformedBytesError as error:
            raise ConfigError(f"the message is not a JointTrajectory in CDR ({error})") from None
        command = read_trajectory(
            (fields.stamp_ns, fields.frame_id), fields.joint_names, fields.points, self.joints,
            MAX_POINTS,
        )  # fmt: skip
        order = np.argsort(command.columns)  # the message's columns in actuator order
        knots = command.knots
        columns = [None if v is None else v[:, order] for v in
                   (knots.positions, knots.velocities, knots.accelerations)]  # fmt: skip
        reordered = type(knots)(knots.times_s, *columns)
        position, velocity = self.plant.actuated()
        state = JointSamples(position, velocity, np.zeros_like(position))
        start_ns = command.stamp_ns or now_ns
        self.dropped_points += self.follower.replace(
            reordered, start_ns / NS_PER_S, now_ns / NS_PER_S, state
        )
        self.received += 1

    def command(self, now_ns: int) -> np.ndarray:
        """The actuators' command now: PID efforts, or the desired positions for servos."""
        t_s = now_ns / NS_PER_S
        if not self.effort:
            return self.follower.desired(t_s)[0]
        position, velocity = self.plant.actuated()
        return self.follower.effort(t_s, position, velocity)

    def goal(self, now_ns: int) -> dict[str, object]:
        """Whether the last trajectory has ended, and how far the joints are from its end."""
        position, _ = self.plant.actuated()
        error = float(np.max(np.abs(self.follower.final_positions - position)))
        ended = now_ns / NS_PER_S >= self.follower.end_s
        return {
            "trajectories": self.received,
            "trajectory_ended": ended,
            "goal_error": error,
            "at_goal": ended and error <= self.tolerance,
        }
