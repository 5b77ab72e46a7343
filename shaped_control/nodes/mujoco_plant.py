"""The ``mujoco_plant`` node: a MuJoCo model as the plant, behind ros2_control's interfaces.

Commands come in by ``input``: ``commands``, a ``std_msgs/Float64MultiArray`` on
``~/commands`` (as forward_command_controller takes them: one value per actuator, in
``actuators`` order; position setpoints of servos or efforts of motors, by
``command_interface``), or ``joint_trajectory``, a ``trajectory_msgs/JointTrajectory`` on
``~/joint_trajectory`` tracked by a built-in follower that behaves like a
JointTrajectoryController with a PID on effort (nodes/mujoco_follow: the controller's
interpolation, a stamp of zero is now, a new trajectory replaces the running one from the
measured state, points in the past are dropped; servos get the desired position). The joints go
out as ``sensor_msgs/JointState`` on ``/joint_states`` (as joint_state_broadcaster
publishes them: position, velocity and actuator effort of each of ``joints``), and the
payload body's world pose and velocity as ``nav_msgs/Odometry`` on ``/payload/truth``
(recorded for analysis; no sensor sees it, and identification never reads it).

Lockstep (the plant owns sim time): at t_k = k * control period it publishes the joint
states, the truth and /clock, then waits for one command, holds it for the period
(``control_period_s / timestep_s`` physics steps) and publishes t_k+1: a run is equal bit
for bit to any other with the same commands. A command late by more than
``step_timeout_s`` (wall time) is warned about and still waited for: the state is not
re-sent, since a Float64MultiArray has no stamp and a second answer would be taken as the
next step's command. With a trajectory input the plant has no one to wait for: in lockstep
it steps itself (``LOCKSTEP_BATCH`` steps per 1 ms turn of a wall-clock timer at most,
so messages are taken between turns) and a trajectory stamped ahead of sim time starts
exactly at its stamp.
Realtime: a wall-clock timer at the control period publishes the state and steps with the
latest command (or the follower's); a tick later than half a period is counted. A command
of the wrong length or not finite, or a trajectory that cannot be followed, is dropped and
counted. An unstable physics step stops the plant with an error; nothing non-finite is
ever published. ``/diagnostics`` (every second, stamped with sim time in lockstep): steps,
drops by reason, late commands, the fault, realtime lateness, the follower's goal.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from shaped_control.bag.cdr_layouts import joint_state_layout
from shaped_control.config import RosArguments
from shaped_control.core.errors import ConfigError
from shaped_control.core.parameters import NodeValues, TimeModel, node_parameters
from shaped_control.core.scenario import fixed_steps, period_ns
from shaped_control.nodes import diagnostics, messages
from shaped_control.nodes.mujoco_follow import FOLLOWER_PARAMETERS, NODE, TrajectoryInput
from shaped_control.nodes.mujoco_follow import plant_spec as _spec
from shaped_control.nodes.mujoco_messages import odometry_layout, read_commands
from shaped_control.nodes.params import NodeParameters, refuse_undeclared, values_as_overrides
from shaped_control.nodes.qos import CHAIN_QOS, DIAGNOSTICS_QOS
from shaped_control.nodes.spin import RosProcess, run_executable
from shaped_control.nodes.usage import Topic, Usage, describe_parameters, topic
from shaped_control.physics.mujoco_plant import (
    CommandInterface,
    MujocoPlant,
    UnstableError,
    shipped_model,
)

JOINT_STATES = "/joint_states"
TRUTH = "/payload/truth"
COMMANDS = "~/commands"
JOINT_TRAJECTORY = "~/joint_trajectory"
#: The inputs: a forward_command_controller's commands, or a JointTrajectoryController's.
INPUTS = ("commands", "joint_trajectory")
#: Lockstep with a trajectory input: most steps per turn of a wall-clock timer of
#: LOCKSTEP_TURN_S (messages are taken between turns).
LOCKSTEP_BATCH = 20
LOCKSTEP_TURN_S = 0.001
#: Wall-clock period of /diagnostics (s).
DIAGNOSTICS_PERIOD_S = 1.0
#: Wall-clock period of the lockstep watchdog: start when ready, re-send on a late command (s).
WATCHDOG_PERIOD_S = 0.05
#: Exit status of a run the physics stopped (bad input is 2).
EXIT_UNSTABLE = 1


#: The node's parameters: the graph's mode and control period, then its own.
PARAMETERS = (
    *(dataclasses.replace(spec, node=NODE) for spec in node_parameters("plant") if spec.shared),
    _spec("input", "commands", "Commands in: Float64MultiArray, or a JointTrajectory followed.",
          choices=INPUTS, read_only=True),
    _spec("model", "crane", "MJCF file, or a shipped model's name (crane, arm).", read_only=True),
    _spec("joints", "trolley,swing,hoist", "Joints published, comma-separated.", read_only=True),
    _spec(
        "actuators", "trolley_servo,hoist_servo", "Actuators commanded, comma-separated.",
        read_only=True,
    ),
    _spec(
        "command_interface", "position", "What a command is: servo setpoints or motor efforts.",
        choices=tuple(kind.value for kind in CommandInterface), read_only=True,
    ),
    _spec(
        "timestep_s", 0.001, "Physics timestep; it must divide control_period_s.", unit="s",
        low=1e-7, high=1.0, read_only=True,
    ),
    _spec("payload", "payload", "Body whose pose and velocity are the truth ('' none).",
          read_only=True),
    _spec("duration_s", 0.0, "Lockstep: stop after this sim time (0: run until stopped).",
          unit="s", low=0.0, high=1e6, read_only=True),
    _spec("step_timeout_s", 1.0, "Lockstep: warn after this wall time without a command.",
          unit="s", low=1e-3, high=3600.0),
    *FOLLOWER_PARAMETERS,
)  # fmt: skip


def names(text: object) -> list[str]:
    """A comma-separated list of names, without blanks."""
    return [name.strip() for name in str(text).split(",") if name.strip()]


def build_plant(values: NodeValues) -> MujocoPlant:
    """The MuJoCo plant of the node's values; raises ConfigError (ModelError) why not."""
    for name in ("joints", "actuators"):
        if not names(values[name]):
            raise ConfigError(f"{NODE}.{name}={values[name]!r} names nothing: expected a,b,...")
    plant = MujocoPlant(
        shipped_model(str(values["model"])),
        names(values["joints"]),
        names(values["actuators"]),
        float(values["control_period_s"]),
        timestep_s=float(values["timestep_s"]),
        interface=CommandInterface(values["command_interface"]),
        payload=str(values["payload"]),
    )
    if values["input"] == "joint_trajectory":
        TrajectoryInput(values, plant)  # the follower's parameters checked
    return plant


class MujocoPlantNode(Node):
    """The MuJoCo plant behind standard interfaces (see the module docstring).

    ``autostart``: in lockstep, start once a command publisher and a joint-state
    subscriber are matched. ``record_history``: keep (t_k, positions..., velocities...,
    efforts...) of every published state in ``history``.
    """

    def __init__(
        self,
        node_name: str = NODE,
        *,
        autostart: bool = True,
        record_history: bool = False,
        **kwargs: Any,
    ) -> None:
        super().__init__(node_name, **kwargs)
        self.parameters = NodeParameters(self, NODE, build_plant, self._apply, PARAMETERS)
        values = self.parameters.values
        self.plant = build_plant(values)
        self.period_ns = period_ns(float(values["control_period_s"]))
        self.n_steps = fixed_steps(float(values["duration_s"]), float(values["control_period_s"]))
        self.step_index = 0
        self.started = self.done = False
        self.fault: str | None = None
        self.step_timeouts = 0
        self.drops = dict.fromkeys(("malformed", "wrong_length", "non_finite", "early"), 0)
        self.history: list[tuple[float, ...]] | None = [] if record_history else None
        #: With ``record_history`` and a payload: (x, y, z) of the payload at every state.
        self.payload_history: list[tuple[float, ...]] = []
        self.late_ticks = self.missed_ticks = 0
        self.max_lateness_s = 0.0
        self.refused_trajectories = 0
        self.last_refusal = ""
        #: Called after every step (a composed graph looks at its end rule there).
        self.on_step: Callable[[], None] | None = None
        #: Lockstep with a trajectory input: while it returns True no step is taken (a
        #: composed graph waits there for a trajectory it sent, so runs are equal bit for bit).
        self.hold: Callable[[], bool] | None = None
        self._command = self.plant.initial_command()
        self._autostart = autostart
        self._sent_wall = 0.0
        joints = self.plant.joint_names
        self._layout = joint_state_layout(joints, len(joints), len(joints), len(joints))
        self._truth_layout = odometry_layout("world", str(values["payload"]))
        self._clock_writer = messages.ClockWriter()
        self._lockstep = self.parameters.mode is TimeModel.LOCKSTEP
        self._states_pub = self.create_publisher(JointState, JOINT_STATES, CHAIN_QOS)
        self._truth_pub = self.create_publisher(Odometry, TRUTH, CHAIN_QOS)
        self._diagnostics_pub = self.create_publisher(
            DiagnosticArray, messages.DIAGNOSTICS, DIAGNOSTICS_QOS
        )
        self.trajectory = self._subscribe(values)
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        if self._lockstep:
            self._clock_pub = self.create_publisher(Clock, messages.CLOCK, CHAIN_QOS)
            self.create_timer(WATCHDOG_PERIOD_S, self._on_watchdog, clock=steady)
            if self.trajectory is not None:
                self.create_timer(LOCKSTEP_TURN_S, self._on_lockstep_turn, clock=steady)
        else:
            self._tick_zero: float | None = None
            self._ticks = 0
            self.create_timer(float(values["control_period_s"]), self._on_tick)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=steady)

    def _subscribe(self, values: NodeValues) -> TrajectoryInput | None:
        """Subscribe to the input: commands, or trajectories for the follower (returned)."""
        if values["input"] == "commands":
            self._commands_sub = self.create_subscription(
                Float64MultiArray, COMMANDS, self._on_command, CHAIN_QOS, raw=True
            )
            return None
        self._commands_sub = self.create_subscription(
            JointTrajectory, JOINT_TRAJECTORY, self._on_trajectory, CHAIN_QOS, raw=True
        )
        return TrajectoryInput(values, self.plant)

    @property
    def time_ns(self) -> int:
        """Sim time of the current state (ns)."""
        return self.step_index * self.period_ns

    def now_ns(self) -> int:
        """The plant's time: sim time in lockstep, the node's clock in realtime (ns)."""
        return self.time_ns if self._lockstep else self.get_clock().now().nanoseconds

    def _apply(self, values: NodeValues, changed: frozenset[str]) -> None:
        """Only step_timeout_s may change at runtime; it is read where it is used."""

    def commanded(self) -> bool:
        """Whether a publisher of the input (commands or trajectories) is matched."""
        return self._commands_sub.get_publisher_count() > 0

    def ready(self) -> bool:
        """Lockstep: whether a commander and a joint-state subscriber are matched."""
        return self.commanded() and self.state_subscribers() > 0

    def state_subscribers(self) -> int:
        """How many subscribers of the joint states are matched."""
        return self._states_pub.get_subscription_count()

    def start(self) -> None:
        """Lockstep: publish the first state; each command then advances one step."""
        if not self.started:
            self.started = True
            self._publish_state(self.time_ns)

    def stop(self, fault: str | None = None) -> None:
        """Stop stepping; ``fault`` says why, if it is an error."""
        self.done = True
        if fault is not None and self.fault is None:
            self.fault = fault
            self.get_logger().error(fault)
            self.publish_diagnostics()

    def _publish_state(self, time_ns: int) -> None:
        """Publish the joint states, the payload truth and (lockstep) the clock at ``time_ns``."""
        sample = self.plant.joints()
        values = np.concatenate((sample.position, sample.velocity, sample.effort))
        if self.history is not None:
            self.history.append((time_ns / messages.NS_PER_S, *values.tolist()))
            if self.plant.has_payload:
                self.payload_history.append(tuple(self.plant.payload().position.tolist()))
        self._states_pub.publish(self._layout.pack(time_ns, values.tolist()))
        if self.plant.has_payload:
            self._publish_truth(time_ns)
        if self._lockstep:
            self._clock_pub.publish(self._clock_writer.fill(time_ns))
        self._sent_wall = time.monotonic()

    def _publish_truth(self, time_ns: int) -> None:
        payload = self.plant.payload()
        w, x, y, z = payload.orientation.tolist()
        values = [*payload.position.tolist(), x, y, z, w]
        values += [*payload.linear.tolist(), *payload.angular.tolist()]
        self._truth_pub.publish(self._truth_layout.pack(time_ns, values))

    def _on_command(self, data: bytes) -> None:
        try:
            command = np.asarray(read_commands(data), dtype=float)
        except ValueError as error:
            self._drop("malformed", str(error))
            return
        if command.shape != self._command.shape:
            self._drop("wrong_length", f"{command.size} values, expected {self._command.size}")
            return
        if not np.isfinite(command).all():
            self._drop("non_finite", "a value is not finite")
            return
        if not self._lockstep:
            self._command = command
            return
        if self.done:
            return  # the run is over: an answer still in flight is no fault
        if not self.started:
            self._drop("early", "the plant has not started")
            return
        self._command = command
        self._step()
        if not self.done:
            self._publish_state(self.time_ns)

    def _on_trajectory(self, data: bytes) -> None:
        """A trajectory for the follower: it replaces the running one from now."""
        assert self.trajectory is not None
        if self.done:
            return
        try:
            self.trajectory.take(data, self.now_ns())
        except ConfigError as error:
            self.refused_trajectories += 1
            self.last_refusal = str(error)
            self.get_logger().warn(
                f"refused a trajectory on {self._commands_sub.topic_name}: {error}",
                throttle_duration_sec=1.0,
            )

    def _on_lockstep_turn(self) -> None:
        """Lockstep with the follower: step (a batch), publishing each state."""
        assert self.trajectory is not None
        for _ in range(LOCKSTEP_BATCH):
            if not self.started or self.done or (self.hold is not None and self.hold()):
                return
            self._command = self.trajectory.command(self.time_ns)
            self._step()
            if not self.done:
                self._publish_state(self.time_ns)

    def _drop(self, reason: str, why: str) -> None:
        self.drops[reason] += 1
        self.get_logger().warn(
            f"dropped a command on {self._commands_sub.topic_name}: {why} "
            f"({self.drops[reason]} so far)",
            throttle_duration_sec=1.0,
        )

    def _step(self, periods: int = 1) -> None:
        """Hold the command for ``periods`` control periods; stop on an unstable step."""
        try:
            for _ in range(periods):
                self.plant.step(self._command)
        except UnstableError as error:
            self.stop(f"{error}: the plant stopped, and published nothing after it")
            return
        self.step_index += periods
        self.done |= 0 < self.n_steps <= self.step_index  # duration_s reached
        if self.on_step is not None:
            self.on_step()

    def _on_watchdog(self) -> None:
        """Lockstep: start when ready; warn when the command is late."""
        if not self.started:
            if self._autostart and self.ready():
                self.start()
            return
        timeout_s = float(self.parameters.values["step_timeout_s"])
        if (
            self.trajectory is None
            and not self.done
            and time.monotonic() - self._sent_wall > timeout_s
        ):
            self.step_timeouts += 1
            self._sent_wall = time.monotonic()  # warn once per timeout
            self.get_logger().warn(
                f"no command for t={self.time_ns / messages.NS_PER_S:.6f} s after "
                f"{timeout_s:g} s (step_timeout_s): still waiting"
            )

    def _on_tick(self) -> None:
        """Realtime: publish the state now, then step with the command (or the follower's)."""
        self._count_lateness()
        if not self.done:
            now_ns = self.get_clock().now().nanoseconds
            self._publish_state(now_ns)
            if self.trajectory is not None:
                self._command = self.trajectory.command(now_ns)
            self._step()

    def _count_lateness(self) -> None:
        """Realtime: how late this tick is against the schedule of the first one."""
        period_s = self.period_ns / messages.NS_PER_S
        now = time.monotonic()
        if self._tick_zero is None:
            self._tick_zero = now
            return
        self._ticks += 1
        late_s = now - (self._tick_zero + self._ticks * period_s)
        if late_s >= period_s:  # the timer skipped ticks: count them, keep the schedule
            skipped = int(late_s // period_s)
            self._ticks += skipped
            self.missed_ticks += skipped
            late_s -= skipped * period_s
        self.max_lateness_s = max(self.max_lateness_s, late_s)
        self.late_ticks += late_s > 0.5 * period_s

    def status(self) -> tuple[bytes, str, dict[str, object]]:
        """The diagnostics: level, message and values (see the module docstring)."""
        values: dict[str, object] = {
            "mode": self.parameters.mode.value,
            "input": str(self.parameters.values["input"]),
            "steps": self.step_index,
            "sim_time_s": self.time_ns / messages.NS_PER_S,
            **{f"dropped_{reason}": count for reason, count in self.drops.items()},
            "dropped_trajectories": self.refused_trajectories,
            "step_timeouts": self.step_timeouts,
            "unstable": self.fault is not None,
        }
        if not self._lockstep:
            values.update(late_ticks=self.late_ticks, missed_ticks=self.missed_ticks,
                          max_lateness_s=self.max_lateness_s)  # fmt: skip
        if self.trajectory is not None:
            values.update(self.trajectory.goal(self.now_ns()))
        if self.last_refusal:
            values["last_refusal"] = self.last_refusal
        if self.fault is not None:
            return diagnostics.ERROR, self.fault, values
        troubles = sum(self.drops.values()) + self.refused_trajectories + self.step_timeouts
        troubles += self.late_ticks + self.missed_ticks
        state = "stopped" if self.done else "stepping" if self.started else "waiting"
        return (diagnostics.WARN if troubles else diagnostics.OK), state, values

    def publish_diagnostics(self) -> None:
        """Publish the status on /diagnostics (stamped with sim time in lockstep)."""
        level, message, values = self.status()
        stamp = self.time_ns if self._lockstep else None
        diagnostics.publish(self, self._diagnostics_pub, level, message, values, stamp_ns=stamp)


def _usage() -> Usage:
    parts = [
        f"parameters (--ros-args -p name:=value, or --params-file FILE with a '{NODE}:' section):",
        describe_parameters(PARAMETERS),
    ]
    return Usage(
        NODE,
        __doc__ or "",
        publishes=(
            Topic(JOINT_STATES, "sensor_msgs/msg/JointState", "position, velocity, effort"),
            Topic(TRUTH, "nav_msgs/msg/Odometry", "the payload's world pose and velocity"),
            topic(messages.CLOCK, "lockstep: sim time"),
            topic(messages.DIAGNOSTICS, "steps, drops, faults, lateness, the goal"),
        ),
        subscribes=(
            Topic(
                f"/{NODE}/commands",
                "std_msgs/msg/Float64MultiArray",
                "input commands: one per actuator",
            ),
            Topic(
                f"/{NODE}/joint_trajectory",
                "trajectory_msgs/msg/JointTrajectory",
                "input joint_trajectory: followed as a JointTrajectoryController, PID on effort",
            ),
        ),
        parameters="\n".join(parts),
        parameter_names=tuple(sorted(spec.name for spec in PARAMETERS)),
    )


USAGE = _usage()


def _main(process: RosProcess, _: argparse.Namespace, arguments: RosArguments) -> int:
    """Run the node until its duration, a signal or a fault; a fault is one line and 1."""
    given = arguments.node_values(NODE)
    node = process.add(
        MujocoPlantNode(context=process.context, parameter_overrides=values_as_overrides(given))
    )
    refuse_undeclared(node, USAGE.parameter_names)
    process.spin(lambda: node.done)
    if node.fault is not None:
        print(f"error: {node.fault}", file=sys.stderr)
        return EXIT_UNSTABLE
    return 0


def main(args: Sequence[str] | None = None) -> int:
    """The ``mujoco_plant`` executable."""
    return run_executable(args, USAGE, _main)


if __name__ == "__main__":
    sys.exit(main())
