"""The command shaper: puts input shaping in front of any ros2_control robot, joint by joint.

One node per input, of the type parameter ``input`` says, each joint (or twist axis) with
its own shaper (``<joint>.type``, ``<joint>.wn_rad_s``, ``<joint>.zeta``, ... as the
graph's shaper node takes them), read from a params file and changeable at runtime:

- ``joint_trajectory``: a ``trajectory_msgs/JointTrajectory`` on ``~/joint_trajectory``
  (send it here instead of to the JointTrajectoryController) becomes the shaped
  trajectory on ``/<controller>/joint_trajectory``: sampled every ``sample_period_s`` as
  the controller interpolates it, each joint convolved, joint names, frame and stamp
  kept, the final positions exactly the input's; a new trajectory replaces a running one
  from where the shaped output is (core/trajectory_shaping).
- ``commands``: ``std_msgs/Float64MultiArray`` on ``~/commands`` (a
  forward_command_controller's input, the values in the order of ``joints``), to
  ``/<controller>/commands``; ``joint_states``: ``sensor_msgs/JointState`` setpoints on
  ``~/joint_commands`` (the ``interface`` field: position or velocity), to
  ``/<controller>/joint_commands``; ``twist`` and ``twist_stamped``:
  ``geometry_msgs/Twist(Stamped)`` on ``~/cmd_vel``, shaped per axis, to
  ``/<controller>/cmd_vel``. Streamed setpoints are held as they come and shaped on the
  grid of ``sample_period_s`` (core/joint_shapers ``SetpointStream``): stale after
  ``timeout_s``, a position is held and a velocity becomes 0.

Every topic is remappable. Realtime (``mode: realtime``): a timer on the node's clock
paces the stream. Lockstep (the default): /clock paces it and is the time of a
trajectory's "now". A message that cannot be shaped is refused with one line naming the
field and the value, counted on /diagnostics by reason, and nothing reaches the
controller.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from shaped_control.core.discrete import DiscreteShaper
from shaped_control.core.errors import ConfigError, shown
from shaped_control.core.joint_shapers import (
    COMMAND_SHAPER,
    DEFAULT_CONTROLLER,
    JOINT_ROWS,
    NODE_ROWS,
    TOPIC_NAME,
    TWIST_AXES,
    CommandError,
    CommandInput,
    SetpointStream,
    design_joint_shapers,
    joint_rows,
    read_named,
    read_values,
    require_axes,
    require_joints,
)
from shaped_control.core.parameters import NodeValues, TimeModel
from shaped_control.core.trajectory_shaping import TrajectoryShaper, read_trajectory
from shaped_control.nodes import diagnostics, messages
from shaped_control.nodes.diagnostics import DropCounter
from shaped_control.nodes.params import NodeParameters
from shaped_control.nodes.qos import CHAIN_QOS, DIAGNOSTICS_QOS
from shaped_control.nodes.spin import run_node
from shaped_control.nodes.trajectory_cdr import (
    MalformedBytesError,
    decode_trajectory,
    encode_trajectory,
)
from shaped_control.nodes.usage import Topic, Usage, describe_parameters

NS_PER_S = messages.NS_PER_S
#: Wall-clock period of the diagnostics (s).
DIAGNOSTICS_PERIOD_S = 1.0
#: At most one refusal line on the log this often (s); every refusal is counted.
REFUSAL_LOG_PERIOD_S = 1.0
#: Depth of the command topics (reliable): a burst of setpoints is not lost.
COMMAND_DEPTH = 10


def _declare_joints(node: Node) -> tuple[str, ...]:
    """Declare the read-only ``joints`` (a string array) and return it checked."""
    description = ParameterDescriptor(
        description="The joints shaped, in the order of the commands (for a twist: its "
        "axes, linear.x ... angular.z); each has its shaper under <joint>.<name>.",
        read_only=True,
    )
    try:
        value = node.declare_parameter("joints", Parameter.Type.STRING_ARRAY, description).value
    except InvalidParameterTypeException as error:
        raise ConfigError(
            f"{COMMAND_SHAPER}.joints={shown(error.parameter.value)} is not a list of joint "
            "names: expected e.g. [shoulder, elbow]"
        ) from None
    return require_joints(list(value or ()))


class CommandShaperNode(Node):
    """Shapes the commands of one input (parameter ``input``) joint by joint."""

    def __init__(self, node_name: str = COMMAND_SHAPER, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.joints = _declare_joints(self)
        rows = NODE_ROWS + tuple(row for joint in self.joints for row in joint_rows(joint))
        self.parameters = NodeParameters(self, "command_shaper", self._design, self._apply, rows)
        values = self.parameters.values
        self.command = CommandInput(values["input"])
        self.lockstep = TimeModel(values["mode"]) is TimeModel.LOCKSTEP
        self.period_ns = round(float(values["sample_period_s"]) * NS_PER_S)
        controller = str(values["controller"]) or DEFAULT_CONTROLLER[self.command]
        name = TOPIC_NAME[self.command]
        self.input_topic = f"~/{name}"
        self.output_topic = f"/{controller}/{name}"
        self.drops = DropCounter(self.get_logger())
        self.last_refusal = ""
        self.shaped = 0  # trajectories or stream samples published
        self._clock_ns = 0  # lockstep: the last /clock
        self._logged = -1e9
        self.trajectory: TrajectoryShaper | None = None
        self.stream: SetpointStream | None = None
        self._diagnostics_pub = self.create_publisher(
            DiagnosticArray, messages.DIAGNOSTICS, DIAGNOSTICS_QOS
        )
        if self.command is CommandInput.JOINT_TRAJECTORY:
            self._start_trajectory(values)
        else:
            self._start_stream(values)
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=steady)

    # -- parameters -----------------------------------------------------------------------

    def _design(self, values: NodeValues) -> tuple[DiscreteShaper, ...]:
        """Every joint's shaper from ``values``; ConfigError naming the joint if bad."""
        if CommandInput(values["input"]) in (CommandInput.TWIST, CommandInput.TWIST_STAMPED):
            require_axes(self.joints)
        return design_joint_shapers(values, self.joints, float(values["sample_period_s"]))

    def _apply(self, values: NodeValues, changed: frozenset[str]) -> None:
        shapers = self._design(values)
        if self.trajectory is not None:
            self.trajectory.retarget(shapers)
            self.trajectory.max_samples = int(values["max_samples"])
        if self.stream is not None:
            self.stream.bank.retarget(shapers)
            self.stream.set_timeout(round(float(values["timeout_s"]) * NS_PER_S))
        self.get_logger().info(f"parameters changed ({', '.join(sorted(changed))}), no jump")

    # -- time -----------------------------------------------------------------------------

    def now_ns(self) -> int:
        """The node's time: the last /clock in lockstep, else the node's clock."""
        return self._clock_ns if self.lockstep else self.get_clock().now().nanoseconds

    def _on_clock(self, message: Clock) -> None:
        self._clock_ns = messages.stamp_ns(message.clock)
        if self.stream is not None:
            self._tick()

    def _pace(self) -> None:
        """Lockstep: follow /clock; realtime: a timer every sample period."""
        if self.lockstep:
            self.create_subscription(Clock, "/clock", self._on_clock, CHAIN_QOS)
        elif self.stream is not None:
            self.create_timer(self.period_ns / NS_PER_S, lambda: self._tick(timer=True))

    # -- refusals -------------------------------------------------------------------------

    def refuse(self, error: ConfigError) -> None:
        """Count a refused message by reason and log its one line (throttled)."""
        reason = error.reason if isinstance(error, CommandError) else "malformed"
        self.drops.drop(self.input_topic, messages.MessageFault(reason))
        self.last_refusal = str(error)
        now = time.monotonic()
        if now - self._logged >= REFUSAL_LOG_PERIOD_S:
            self._logged = now
            self.get_logger().warn(f"refused a message on {self.input_topic}: {error}")

    # -- trajectories ---------------------------------------------------------------------

    def _start_trajectory(self, values: NodeValues) -> None:
        self.trajectory = TrajectoryShaper(
            self.joints,
            self._design(values),
            float(values["sample_period_s"]),
            int(values["max_samples"]),
        )
        self._publisher = self.create_publisher(JointTrajectory, self.output_topic, COMMAND_DEPTH)
        self.create_subscription(
            JointTrajectory, self.input_topic, self._on_trajectory, COMMAND_DEPTH, raw=True
        )
        if values["state_topic"]:
            self.create_subscription(
                JointState, str(values["state_topic"]), self._on_state, COMMAND_DEPTH
            )
        self._pace()

    def _on_state(self, message: JointState) -> None:
        """Where the joints are, for a first trajectory that starts away from its first point."""
        try:
            positions = read_named(message.name, message.position, self.joints, "position")
        except ConfigError:
            return  # a state topic with other joints: nothing to learn from it
        assert self.trajectory is not None
        self.trajectory.set_rest(positions)

    def _on_trajectory(self, data: bytes) -> None:
        assert self.trajectory is not None
        try:
            shaped = shape_trajectory_bytes(self.trajectory, data, self.now_ns())
        except ConfigError as error:
            self.refuse(error)
            return
        self._publisher.publish(shaped)
        self.shaped += 1

    # -- streams --------------------------------------------------------------------------

    def _start_stream(self, values: NodeValues) -> None:
        adapter = STREAMS[self.command]
        velocity = values["interface"] == "velocity" or adapter.velocity
        self.field = "velocity" if velocity else "position"
        self.stream = SetpointStream(
            self._design(values),
            self.period_ns,
            round(float(values["timeout_s"]) * NS_PER_S),
            hold=not velocity,
        )
        self.adapter = adapter
        self.axis_paths = tuple(tuple(joint.split(".")) for joint in self.joints)
        self.frame_id = ""
        self._latest: Any = None
        self._publisher = self.create_publisher(adapter.type, self.output_topic, COMMAND_DEPTH)
        self.create_subscription(adapter.type, self.input_topic, self._on_setpoint, COMMAND_DEPTH)
        self._pace()

    def _on_setpoint(self, message: Any) -> None:
        assert self.stream is not None
        now = self.now_ns()
        try:
            values, stamp = self.adapter.read(self, message)
        except ConfigError as error:
            self.refuse(error)
            return
        verdict = self.stream.offer(values, stamp or None, now)
        if verdict.accepted:
            self._latest = message
            self.frame_id = getattr(getattr(message, "header", None), "frame_id", "")
        else:
            self.drops.drop(self.input_topic, verdict)

    def latest_twist(self) -> Twist | None:
        """The twist of the latest command while fresh (None before one, or when stale)."""
        if self._latest is None or (self.stream is not None and self.stream.stale):
            return None
        return getattr(self._latest, "twist", self._latest)

    def _tick(self, *, timer: bool = False) -> None:
        assert self.stream is not None
        shaped = self.stream.tick(self.now_ns(), timer=timer)
        if shaped is None:
            return
        assert self.stream.grid_ns is not None
        self._publisher.publish(self.adapter.write(self, shaped, self.stream.grid_ns))
        self.shaped += 1

    # -- diagnostics ----------------------------------------------------------------------

    def publish_diagnostics(self) -> None:
        """Publish the status: the input, what was shaped, what was refused and why."""
        level = diagnostics.WARN if self.drops.counts else diagnostics.OK
        message = "shaping" if self.shaped else f"waiting for {self.input_topic}"
        values: dict[str, object] = {
            "input": self.command.value,
            "joints": ", ".join(self.joints),
            "output": self.output_topic,
            "shaped": self.shaped,
            **self.drops.by_reason(),
            **self.drops.by_topic(),
        }
        if self.stream is not None:
            values.update(
                periods=self.stream.periods,
                missed_periods=self.stream.missed,
                stale=self.stream.stale,
                stale_events=self.stream.stale_events,
                switching=self.stream.bank.switching,
            )
        if self.last_refusal:
            values["last_refusal"] = self.last_refusal
        stamp = self._clock_ns if self.lockstep else None
        diagnostics.publish(self, self._diagnostics_pub, level, message, values, stamp_ns=stamp)


def shape_trajectory_bytes(shaper: TrajectoryShaper, data: bytes, now_ns: int) -> bytes:
    """A JointTrajectory's CDR bytes shaped: read, checked, shaped, written (the node's path).

    Raises ConfigError (a CommandError naming the field and the value) if it is refused.
    """
    try:
        fields = decode_trajectory(data, shaper.max_samples)
    except MalformedBytesError as error:
        raise CommandError(
            f"the message is not a JointTrajectory in little-endian CDR ({error})"
        ) from None
    header = (fields.stamp_ns, fields.frame_id)
    command = read_trajectory(
        header, fields.joint_names, fields.points, shaper.joints, shaper.max_samples
    )
    shaped = shaper.shape(command, now_ns)
    samples = shaped.samples
    return encode_trajectory(
        shaped.stamp_ns,
        shaped.frame_id,
        shaped.joint_names,
        shaped.times_from_start_ns,
        (samples.positions, samples.velocities, samples.accelerations),
    )


@dataclass(frozen=True)
class StreamFormat:
    """How one streamed message type is read (the joints' values, the stamp or 0) and written."""

    type: type
    read: Callable[[CommandShaperNode, Any], tuple[list[float], int]]
    write: Callable[[CommandShaperNode, list[float], int], Any]
    velocity: bool = False  # a twist is a velocity whatever ``interface`` says


def _read_commands(node: CommandShaperNode, message: Float64MultiArray) -> tuple[list[float], int]:
    return read_values(message.data, node.joints, "data"), 0


def _write_commands(node: CommandShaperNode, shaped: list[float], grid_ns: int) -> Any:
    return Float64MultiArray(data=shaped)


def _read_joint_commands(node: CommandShaperNode, message: JointState) -> tuple[list[float], int]:
    values = getattr(message, node.field)
    stamp = messages.stamp_ns(message.header.stamp)
    return read_named(message.name, values, node.joints, node.field), stamp


def _write_joint_commands(node: CommandShaperNode, shaped: list[float], grid_ns: int) -> Any:
    message = JointState(name=list(node.joints))
    setattr(message, node.field, shaped)
    messages.set_stamp(message.header.stamp, grid_ns)
    return message


_AXIS_PATHS = tuple(tuple(axis.split(".")) for axis in TWIST_AXES)


def _axis(twist: Twist, path: tuple[str, ...]) -> float:
    part, axis = path
    return float(getattr(getattr(twist, part), axis))


def _set_axis(twist: Twist, path: tuple[str, ...], value: float) -> None:
    part, axis = path
    setattr(getattr(twist, part), axis, value)


def _read_twist(node: CommandShaperNode, twist: Twist) -> list[float]:
    """The shaped axes' values of ``twist``; every axis must be finite (the rest passes)."""
    read_values([_axis(twist, path) for path in _AXIS_PATHS], TWIST_AXES, "twist axis")
    return [_axis(twist, path) for path in node.axis_paths]


def _fill_twist(node: CommandShaperNode, shaped: list[float], twist: Twist) -> None:
    """Fill ``twist``: the shaped axes, the others from the latest command (0 when stale)."""
    latest = node.latest_twist()
    for path in _AXIS_PATHS:
        _set_axis(twist, path, 0.0 if latest is None else _axis(latest, path))
    for path, value in zip(node.axis_paths, shaped, strict=True):
        _set_axis(twist, path, value)


def _write_twist(node: CommandShaperNode, shaped: list[float], grid_ns: int) -> Any:
    message = Twist()
    _fill_twist(node, shaped, message)
    return message


def _read_twist_stamped(node: CommandShaperNode, message: TwistStamped) -> tuple[list[float], int]:
    return _read_twist(node, message.twist), messages.stamp_ns(message.header.stamp)


def _write_twist_stamped(node: CommandShaperNode, shaped: list[float], grid_ns: int) -> Any:
    message = TwistStamped()
    message.header.frame_id = node.frame_id
    messages.set_stamp(message.header.stamp, grid_ns)
    _fill_twist(node, shaped, message.twist)
    return message


STREAMS = {
    CommandInput.COMMANDS: StreamFormat(Float64MultiArray, _read_commands, _write_commands),
    CommandInput.JOINT_STATES: StreamFormat(
        JointState, _read_joint_commands, _write_joint_commands
    ),
    CommandInput.TWIST: StreamFormat(
        Twist, lambda node, message: (_read_twist(node, message), 0), _write_twist, True
    ),
    CommandInput.TWIST_STAMPED: StreamFormat(
        TwistStamped, _read_twist_stamped, _write_twist_stamped, True
    ),
}


def _usage() -> Usage:
    """--help: what the node does, its topics and parameters (per-joint rows once)."""
    joints = "\n".join(
        line.replace("  ", "  <joint>.", 1)
        if line.startswith("  ") and not line.startswith("   ")
        else line
        for line in describe_parameters(JOINT_ROWS).splitlines()
    )
    text = (
        f"parameters (--ros-args -p name:=value, or --params-file FILE with a "
        f"'{COMMAND_SHAPER}:' section):\n  joints = []  (read-only)\n"
        "      The joints shaped, in the order of the commands (a twist: its axes).\n"
        + describe_parameters(NODE_ROWS)
        + "\nper joint (a mapping under the joint's name in the params file):\n"
        + joints
    )
    names = tuple(sorted(("joints", *(spec.name for spec in NODE_ROWS))))
    topics = (
        Topic(
            "~/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", "input: joint_trajectory"
        ),
        Topic("~/commands", "std_msgs/msg/Float64MultiArray", "input: commands"),
        Topic("~/joint_commands", "sensor_msgs/msg/JointState", "input: joint_states"),
        Topic("~/cmd_vel", "geometry_msgs/msg/Twist(Stamped)", "input: twist, twist_stamped"),
        Topic(
            "/joint_states", "sensor_msgs/msg/JointState", "where the joints start (state_topic)"
        ),
        Topic("/clock", "rosgraph_msgs/msg/Clock", "lockstep: paces the stream"),
    )
    outputs = (
        Topic("/<controller>/<topic>", "the input's type", "the shaped commands"),
        Topic(messages.DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", "status, refusals"),
    )
    return Usage(COMMAND_SHAPER, __doc__ or "", outputs, topics, text, names)


USAGE = _usage()


def main(args: Sequence[str] | None = None) -> int:
    """The ``command_shaper`` executable."""
    return run_node(CommandShaperNode, USAGE, args)


if __name__ == "__main__":
    sys.exit(main())
