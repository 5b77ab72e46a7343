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
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import replace

from shaped_control.core.discrete import DiscreteShaper, StreamingShaper
from shaped_control.core.errors import ConfigError, shown
from shaped_control.core.freshness import StampVerdict, Window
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


class CommandError(ConfigError):
    """A command message that cannot be shaped; ``reason`` says which kind (for counting)."""

    reason = "malformed"


class MisnamedCommandError(CommandError):
    """Joint names that do not match the shaper's joints."""

    reason = "misnamed"


class NonFiniteCommandError(CommandError):
    """A NaN or infinite value in a command."""

    reason = "non_finite"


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
_MODE = replace(
    next(spec for spec in _SHARED if spec.name == "mode"),
    default="realtime",
    description="Time model: realtime (a timer on the node's clock paces the streams and is "
    "a trajectory's now) or lockstep (each /clock tick paces them and is now).",
)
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


def require_joints(joints: Sequence[str]) -> tuple[str, ...]:
    """``joints`` (parameter ``joints``) checked: 1 to MAX_JOINTS distinct usable names.

    A name is a letter, then letters, digits or _ (each joint's shaper is configured under
    its name), or an axis of a twist (``linear.x`` ... ``angular.z``).
    """
    names = tuple(joints)
    where = f"{COMMAND_SHAPER}.joints"
    if not 1 <= len(names) <= MAX_JOINTS:
        raise ConfigError(
            f"{where}={shown(list(names))} has {len(names)} names: expected 1 to {MAX_JOINTS}"
        )
    for index, name in enumerate(names):
        if name not in TWIST_AXES and not (isinstance(name, str) and _JOINT_NAME.fullmatch(name)):
            raise ConfigError(
                f"{where}[{index}]={shown(name)} is not a usable joint name: expected a "
                "letter, then letters, digits or _ (it names the joint's parameters), or an "
                "axis of a twist"
            )
        if name in names[:index]:
            raise ConfigError(
                f"{where}[{index}]={shown(name)} repeats {where}[{names.index(name)}]: "
                "expected each joint once"
            )
    return names


def require_axes(joints: Sequence[str]) -> None:
    """Raise ConfigError unless every joint of a twist input is one of its axes."""
    for index, name in enumerate(joints):
        if name not in TWIST_AXES:
            raise ConfigError(
                f"{COMMAND_SHAPER}.joints[{index}]={shown(name)} is not an axis of a twist: "
                "expected " + ", ".join(TWIST_AXES)
            )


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


def read_values(values: Sequence[float], joints: Sequence[str], field: str) -> list[float]:
    """``values`` (one per joint, in the joints' order) checked: length and finite."""
    if len(values) != len(joints):
        raise CommandError(
            f"{field} has {len(values)} values: expected {len(joints)}, one per joint of "
            f"joints={shown(list(joints))}"
        )
    numbers = [float(value) for value in values]
    for index, value in enumerate(numbers):
        if not math.isfinite(value):
            raise NonFiniteCommandError(
                f"{field}[{index}]={value!r} is not finite: expected a finite number"
            )
    return numbers


def read_named(
    names: Sequence[str], values: Sequence[float], joints: Sequence[str], field: str
) -> list[float]:
    """The values of ``joints`` from a message's ``names`` and ``field`` (a JointState's).

    Every configured joint must be there once; other names are ignored.
    """
    if len(values) != len(names):
        raise CommandError(
            f"{field} has {len(values)} values for {len(names)} names: expected one per name"
        )
    index: dict[str, int] = {}
    for position, name in enumerate(names):
        if name in index:
            raise MisnamedCommandError(
                f"name[{position}]={shown(name)} repeats name[{index[name]}]: expected each "
                "joint once"
            )
        index[name] = position
    for joint in joints:
        if joint not in index:
            raise MisnamedCommandError(
                f"joint {joint!r} of the params is not in name={shown(list(names))}"
            )
    picked = [values[index[joint]] for joint in joints]
    return read_values(picked, joints, field)


class SetpointStream:
    """Streamed setpoints shaped on a fixed sample grid, whatever rate they come at.

    ``offer`` takes a setpoint (a value per joint) stamped ``stamp_ns`` if the freshness
    rule admits it (core/freshness ``Window``: at most ``timeout_ns`` old, one period
    ahead, newer than the one held). ``tick`` is called at the grid's pace (a timer, or
    each /clock tick in lockstep) and shapes one sample per period passed since the last
    (the held setpoint: a zero-order hold over gaps and rate changes); it returns the
    shaped values, or None while no period has passed or nothing was offered yet. A held
    setpoint older than ``timeout_ns`` is stale: a position (``hold``) is kept, a velocity
    becomes 0, so the robot stops, shaped.
    """

    def __init__(
        self, shapers: Sequence[DiscreteShaper], period_ns: int, timeout_ns: int, *, hold: bool
    ) -> None:
        """A stream of ``len(shapers)`` joints on the grid of ``period_ns``."""
        self.bank = StreamBank(shapers)
        self.period_ns = period_ns
        self.window = Window(timeout_ns, period_ns)
        self.hold = hold
        self._longest = max(shaper.length for shaper in shapers)
        self._latest: list[float] | None = None
        self._latest_ns: int | None = None
        self.grid_ns: int | None = None  # the grid time of the last shaped sample
        self.periods = 0  # grid periods passed since the first tick
        self.missed = 0  # of those, periods no tick came for (shaped late, in a batch)
        self.stale = False
        self.stale_events = 0  # times the held setpoint went stale

    def offer(self, values: list[float], stamp_ns: int | None, now_ns: int) -> StampVerdict:
        """Hold ``values`` as the setpoint if admitted; the freshness verdict.

        An unstamped setpoint (``stamp_ns`` None: a Float64MultiArray, a Twist, a zero
        stamp) is fresh on receipt and replaces the held one; a stamped one must be fresh
        and newer than the held one.
        """
        if stamp_ns is None:
            verdict = StampVerdict.FRESH
        else:
            verdict = self.window.admit(stamp_ns, self._latest_ns, now_ns)
        if verdict is StampVerdict.FRESH:
            self._latest, self._latest_ns = values, now_ns if stamp_ns is None else stamp_ns
        return verdict

    def set_timeout(self, timeout_ns: int) -> None:
        """A new staleness bound (a runtime parameter change)."""
        self.window = Window(timeout_ns, self.period_ns)

    def tick(self, now_ns: int, *, timer: bool = False) -> list[float] | None:
        """Shape the periods passed up to ``now_ns``; the last shaped sample or None.

        Paced by /clock (``timer`` False) the periods passed are counted on the grid
        exactly. Paced by a timer of the sample period, each call is a period (the
        timer's jitter does not drop one): more than one only when it came late by at
        least half a period, the rest counted as missed.
        """
        if self._latest is None or self._latest_ns is None:
            return None
        if self.grid_ns is None:
            self.grid_ns, steps = now_ns, 1
        else:
            elapsed = now_ns - self.grid_ns
            if timer:
                steps = max(1, (2 * elapsed + self.period_ns) // (2 * self.period_ns))
            else:
                steps = elapsed // self.period_ns
            if steps <= 0:
                return None
            self.grid_ns += steps * self.period_ns
            self.periods += steps
            self.missed += steps - 1
        fresh = self.window.judge(self._latest_ns, now_ns) is StampVerdict.FRESH
        self.stale_events += int(not fresh and not self.stale)
        self.stale = not fresh
        value = self._latest if fresh or self.hold else [0.0] * len(self._latest)
        # a held input: after the longest shaper's length more steps change nothing
        for _ in range(min(steps, self._longest) - 1):
            self.bank.step(value)
        return self.bank.step(value)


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
    "CommandError",
    "CommandInput",
    "MisnamedCommandError",
    "NonFiniteCommandError",
    "SetpointStream",
    "StreamBank",
    "design_joint_shapers",
    "joint_rows",
    "joint_values",
    "read_named",
    "read_values",
    "require_axes",
    "require_joints",
]
