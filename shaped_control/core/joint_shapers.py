"""A shaper per joint (or per axis of a twist), and the command shaper's parameter table.

Each joint has its own shaper: a type, wn_rad_s, zeta and the other inputs of the graph's
shaper node (extra modes included), or ``none``. Its parameters are the shaper node's rows
of the one parameter table (core/parameters.py), named ``<joint>.<name>``, so a params
file holds ``elbow: {type: zvd, wn_rad_s: 12.0}`` and every value is checked by the same
rule and refused with the same kind of message. ``design_joint_shapers`` realises them on
the sample grid; ``StreamBank`` streams one value per joint through them, sample by
sample, and switches shapers without a jump (StreamingShaper.retarget). Plain numpy: no
ROS import.
"""

from __future__ import annotations

import enum
import re
from collections.abc import Mapping, Sequence
from dataclasses import replace

from shaped_control.core.discrete import DiscreteShaper, StreamingShaper
from shaped_control.core.errors import ConfigError, shown
from shaped_control.core.parameters import NodeValues, ParamSpec, node_parameters
from shaped_control.core.scenario import build_discrete_shaper

#: The node name of the command shaper (its params-file section).
COMMAND_SHAPER = "command_shaper"
#: The six axes of a geometry_msgs/Twist, as joint names of a twist input.
TWIST_AXES = ("linear.x", "linear.y", "linear.z", "angular.x", "angular.y", "angular.z")
#: Most joints (or axes) one command shaper shapes.
MAX_JOINTS = 64
#: A joint name: what a ROS parameter name allows between the dots.
_JOINT_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


class CommandInput(enum.Enum):
    """The message type a command shaper takes (parameter ``input``)."""

    JOINT_TRAJECTORY = "joint_trajectory"  # trajectory_msgs/JointTrajectory, a JTC's input
    COMMANDS = "commands"  # std_msgs/Float64MultiArray, a forward_command_controller's
    JOINT_STATES = "joint_states"  # sensor_msgs/JointState setpoints
    TWIST = "twist"  # geometry_msgs/Twist
    TWIST_STAMPED = "twist_stamped"  # geometry_msgs/TwistStamped


#: The controller each input feeds by default (the output topic is <controller>/<topic>).
DEFAULT_CONTROLLER = {
    CommandInput.JOINT_TRAJECTORY: "joint_trajectory_controller",
    CommandInput.COMMANDS: "forward_position_controller",
    CommandInput.JOINT_STATES: "joint_command_controller",
    CommandInput.TWIST: "diff_drive_controller",
    CommandInput.TWIST_STAMPED: "diff_drive_controller",
}
#: The topic name of each input, under the shaper's name in and the controller's out.
TOPIC_NAME = {
    CommandInput.JOINT_TRAJECTORY: "joint_trajectory",
    CommandInput.COMMANDS: "commands",
    CommandInput.JOINT_STATES: "joint_commands",
    CommandInput.TWIST: "cmd_vel",
    CommandInput.TWIST_STAMPED: "cmd_vel",
}


def _p(name: str, default: object, description: str, **kw: object) -> ParamSpec:
    return ParamSpec(node=COMMAND_SHAPER, name=name, default=default, description=description, **kw)


_GRAPH_SHAPER = node_parameters("shaper")
_SHARED = tuple(replace(spec, node=COMMAND_SHAPER) for spec in _GRAPH_SHAPER if spec.shared)
_MODE = next(spec for spec in _SHARED if spec.name == "mode")
#: The shaper node's own rows: each joint declares them as ``<joint>.<name>``.
JOINT_ROWS = tuple(spec for spec in _GRAPH_SHAPER if not spec.shared)

#: The command shaper's own parameters (the joint list and per-joint rows come on top).
NODE_ROWS = (
    _MODE,
    _p(
        "input",
        CommandInput.JOINT_TRAJECTORY.value,
        "The message type shaped: joint_trajectory (to a JointTrajectoryController), "
        "commands (Float64MultiArray, forward_command_controller), joint_states "
        "(JointState setpoints), twist or twist_stamped (per axis).",
        choices=tuple(item.value for item in CommandInput),
        read_only=True,
    ),
    _p(
        "interface",
        "position",
        "What commands and joint_states carry: position or velocity setpoints.",
        choices=("position", "velocity"),
        read_only=True,
    ),
    _p(
        "controller",
        "",
        "The controller fed: the output topic is /<controller>/<topic> ('' for the input's "
        "usual controller: joint_trajectory_controller, forward_position_controller, ...).",
        read_only=True,
    ),
    _p(
        "sample_period_s",
        0.005,
        "Period of the shaped output: of the points of a shaped trajectory, and of the "
        "stream of shaped setpoints.",
        unit="s",
        low=1e-4,
        high=1.0,
        read_only=True,
    ),
    _p(
        "timeout_s",
        0.5,
        "A streamed setpoint older than this is stale: a position is held, a velocity "
        "becomes 0 (the robot stops, shaped).",
        unit="s",
        low=0.0,
        low_open=True,
        high=3600.0,
    ),
    _p(
        "max_samples",
        100_000,
        "Most samples per joint of one shaped trajectory (and points of one input): the "
        "bound on the cost of shaping one trajectory.",
        low=1,
        high=10_000_000,
    ),
    _p(
        "state_topic",
        "/joint_states",
        "JointState topic read for where the joints are before the first trajectory "
        "('' for none: the first trajectory then starts at its first point).",
        read_only=True,
    ),
)


def joint_rows(joint: str) -> tuple[ParamSpec, ...]:
    """The shaper rows of ``joint``: the graph shaper's, named ``<joint>.<name>``."""
    return tuple(
        replace(spec, node=COMMAND_SHAPER, name=f"{joint}.{spec.name}") for spec in JOINT_ROWS
    )


def require_joints(joints: Sequence[str], command: CommandInput) -> tuple[str, ...]:
    """``joints`` (parameter ``joints``) checked: 1 to MAX_JOINTS distinct names.

    A twist's joints are its axes (``linear.x`` ... ``angular.z``); other names must be
    valid parameter names, as each joint's shaper is configured under its name.
    """
    names = tuple(joints)
    where = f"{COMMAND_SHAPER}.joints"
    if not 1 <= len(names) <= MAX_JOINTS:
        raise ConfigError(
            f"{where}={shown(list(names))} has {len(names)} names: expected 1 to {MAX_JOINTS}"
        )
    twist = command in (CommandInput.TWIST, CommandInput.TWIST_STAMPED)
    for index, name in enumerate(names):
        if twist and name not in TWIST_AXES:
            raise ConfigError(
                f"{where}[{index}]={shown(name)} is not an axis of a twist: expected "
                + ", ".join(TWIST_AXES)
            )
        if not twist and not (isinstance(name, str) and _JOINT_NAME.fullmatch(name)):
            raise ConfigError(
                f"{where}[{index}]={shown(name)} is not a usable joint name: expected a "
                "letter, then letters, digits or _ (it names the joint's parameters)"
            )
        if name in names[:index]:
            raise ConfigError(
                f"{where}[{index}]={shown(name)} repeats {where}[{names.index(name)}]: "
                "expected each joint once"
            )
    return names


def joint_values(values: Mapping[str, object], joint: str) -> NodeValues:
    """The shaper values of ``joint`` under the graph shaper's names (``type``, ``zeta``, ...)."""
    prefix = joint + "."
    return {spec.name: values[prefix + spec.name] for spec in JOINT_ROWS}  # type: ignore[misc]


def design_joint_shapers(
    values: Mapping[str, object], joints: Sequence[str], sample_period_s: float
) -> tuple[DiscreteShaper, ...]:
    """Each joint's shaper realised at ``sample_period_s``; ConfigError naming the joint."""
    shapers = []
    for joint in joints:
        own = {**joint_values(values, joint), "control_period_s": sample_period_s}
        try:
            shapers.append(build_discrete_shaper(own))
        except ConfigError as error:
            raise ConfigError(f"joint {joint}: {error}") from None
    return tuple(shapers)


class StreamBank:
    """One streaming shaper per joint on one sample grid: a value per joint per sample.

    The first sample fills every history (the joints start at rest there); ``retarget``
    switches each joint whose shaper changed without a jump, from the next sample.
    """

    def __init__(self, shapers: Sequence[DiscreteShaper]) -> None:
        """Create the joints' streams (no history yet)."""
        self._streams = [StreamingShaper(shaper, 1) for shaper in shapers]

    @property
    def switching(self) -> bool:
        """Whether a joint is still settling after a retarget."""
        return any(stream.switching for stream in self._streams)

    def step(self, values: Sequence[float]) -> list[float]:
        """Shape one sample (a value per joint); return the shaped values."""
        if len(values) != len(self._streams):
            raise ConfigError(
                f"a sample of {len(values)} values is invalid: expected {len(self._streams)}, "
                "one per joint"
            )
        return [
            stream.step((value,))[0] for stream, value in zip(self._streams, values, strict=True)
        ]

    def retarget(self, shapers: Sequence[DiscreteShaper]) -> None:
        """Switch every joint whose shaper differs to its new one (without a jump)."""
        for stream, shaper in zip(self._streams, shapers, strict=True):
            if not _same(stream.shaper, shaper):
                stream.retarget(shaper)

    def reset(self) -> None:
        """Forget every history (the next sample fills them again)."""
        for stream in self._streams:
            stream.reset()


def _same(first: DiscreteShaper, second: DiscreteShaper) -> bool:
    """Whether two discrete shapers have the same impulses."""
    return (
        first.delays.shape == second.delays.shape
        and bool((first.delays == second.delays).all())
        and bool((first.amplitudes == second.amplitudes).all())
    )


__all__ = [
    "COMMAND_SHAPER",
    "DEFAULT_CONTROLLER",
    "JOINT_ROWS",
    "MAX_JOINTS",
    "NODE_ROWS",
    "TOPIC_NAME",
    "TWIST_AXES",
    "CommandInput",
    "StreamBank",
    "design_joint_shapers",
    "joint_rows",
    "joint_values",
    "require_joints",
]
