"""The parameter table: every tunable of every node, in one place, with no ROS import.

Each row says a parameter's node, name, default, unit, meaning, valid range and whether
it may change at runtime. The ROS nodes declare their parameters from these rows (with
descriptors built from them), the offline simulator reads scenario files through them,
and the CLI documents them, so the three can never disagree.
"""

from __future__ import annotations

import difflib
import enum
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from shaped_control.core.discrete import PLACEMENTS
from shaped_control.core.errors import ConfigError, clip, shown
from shaped_control.core.shapers import SHAPERS, Interval
from shaped_control.core.trajectory import MIN_DURATION_S

ParamValue = bool | int | float | str | tuple[float, ...]


class TimeModel(enum.Enum):
    """How the graph keeps time (parameter ``mode``)."""

    LOCKSTEP = "lockstep"  # the plant owns sim time; each step waits for the whole chain
    REALTIME = "realtime"  # wall-clock timers, latest values


#: The node names of the graph; a scenario file has one section per node.
NODES = ("trajectory", "shaper", "controller", "plant")
#: Section that applies to every node (the standard ROS 2 wildcard).
WILDCARD = "/**"
#: The key under which a params file gives a node its parameters.
ROS_PARAMETERS = "ros__parameters"
#: Sections of nodes outside the control loop that a scenario file may configure too;
#: their parameters are declared and checked by those nodes themselves.
OTHER_SECTIONS = frozenset({"recorder"})


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: default, unit, meaning and the values it accepts."""

    node: str
    name: str
    default: ParamValue
    description: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False
    shared: bool = False  # declared by every node (mode, control period)
    max_items: int | None = None  # a list of 0 to max_items values (None: as many as default)

    @property
    def kind(self) -> type:
        """The Python type of the value (float parameters also accept integers)."""
        return tuple if isinstance(self.default, tuple) else type(self.default)

    @property
    def range_text(self) -> str:
        """The valid values: ``0 < x <= 100``, ``each 0 <= x <= 1e9``, ``one of a / b`` or ''."""
        if self.choices:
            return "one of " + " / ".join(self.choices)
        if self.low is None or self.high is None:
            return ""
        low_op = "<" if self.low_open else "<="
        each = "each " if self.kind is tuple else ""
        most = f", at most {self.max_items} values" if self.max_items is not None else ""
        return f"{each}{self.low:g} {low_op} x <= {self.high:g}{most}"

    def coerce(self, value: Any, where: str | None = None) -> ParamValue:
        """Return ``value`` converted to this parameter's type, or raise ConfigError why not.

        ``where``: the name the message gives the value (default ``node.name``; a command
        line option such as ``--wn`` when the value came from one).
        """
        where = where or f"{self.node}.{self.name}"
        kind = self.kind
        if kind is bool:
            if isinstance(value, bool):
                return value
            raise ConfigError(f"{where}={shown(value)} is not a boolean: expected true or false")
        if kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                if isinstance(value, float) and value.is_integer():
                    return self._check_number(int(value), where)
                raise ConfigError(f"{where}={shown(value)} is not an integer")
            return self._check_number(value, where)
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"{where}={shown(value)} is not a number")
            return self._check_number(float(value), where)
        if kind is tuple:
            return self._coerce_list(value, where)
        return self._coerce_text(value, where)

    def _coerce_list(self, value: Any, where: str) -> tuple[float, ...]:
        """A list parameter's value: as many numbers as it takes, each in range."""
        if isinstance(value, str) or not hasattr(value, "__iter__"):
            raise ConfigError(f"{where}={shown(value)} is not a list of numbers")
        items = list(value)
        if self.max_items is not None and len(items) > self.max_items:
            raise ConfigError(
                f"{where}={shown(items)} has {len(items)} values: expected at most {self.max_items}"
            )
        if self.max_items is None and len(items) != len(self.default):
            raise ConfigError(
                f"{where}={shown(items)} has {len(items)} values: expected {len(self.default)}"
            )
        numbers = []
        for item in items:
            if isinstance(item, bool) or not isinstance(item, int | float):
                raise ConfigError(f"{where}={shown(items)} is not a list of numbers")
            numbers.append(self._check_number(float(item), where))
        return tuple(numbers)

    def _coerce_text(self, value: Any, where: str) -> str:
        """A string parameter's value: one of its choices, if it has any."""
        if not isinstance(value, str):
            raise ConfigError(f"{where}={shown(value)} is not a string")
        if self.choices and value not in self.choices:
            raise ConfigError(
                f"{where}={shown(value)} is not a known choice: expected one of "
                + ", ".join(self.choices)
            )
        return value

    def _check_number(self, number: float, where: str) -> float:
        if not math.isfinite(number):
            raise ConfigError(f"{where}={number!r} is not finite: expected a finite number")
        if self.low is not None and (number <= self.low if self.low_open else number < self.low):
            op = ">" if self.low_open else ">="
            raise ConfigError(
                f"{where}={number!r} is out of range: expected {self.name} {op} {self.low:g}"
            )
        if self.high is not None and number > self.high:
            raise ConfigError(
                f"{where}={number!r} is out of range: expected {self.name} <= {self.high:g}"
            )
        return number


def _p(node: str, name: str, default: ParamValue, description: str, **kw: Any) -> ParamSpec:
    return ParamSpec(node=node, name=name, default=default, description=description, **kw)


_SHARED = (
    _p(
        "*",
        "mode",
        "lockstep",
        "Time model: lockstep (plant owns sim time, deterministic) or "
        "realtime (wall-clock timers, latest values).",
        choices=tuple(model.value for model in TimeModel),
        read_only=True,
        shared=True,
    ),
    _p(
        "*",
        "control_period_s",
        0.001,
        "Control period: the plant's step and the controller's sample time.",
        unit="s",
        low=1e-6,
        high=1.0,
        read_only=True,
        shared=True,
    ),
)

_TRAJECTORY = (
    _p(
        "trajectory",
        "amplitude_m",
        1.0,
        "Move from start_m to start_m + amplitude_m.",
        unit="m",
        low=-100.0,
        high=100.0,
    ),
    _p(
        "trajectory",
        "start_m",
        0.0,
        "Start (and final) position.",
        unit="m",
        low=-100.0,
        high=100.0,
    ),
    _p(
        "trajectory",
        "start_delay_s",
        0.5,
        "Rest before the move starts.",
        unit="s",
        low=0.0,
        high=3600.0,
    ),
    _p(
        "trajectory",
        "ramp_s",
        1.0,
        "Duration of the constant-velocity move out.",
        unit="s",
        low=MIN_DURATION_S,
        high=3600.0,
    ),
    _p(
        "trajectory",
        "wait_s",
        3.0,
        "Time at the target (the process happens here).",
        unit="s",
        low=0.0,
        high=3600.0,
    ),
    _p(
        "trajectory",
        "return_s",
        1.0,
        "Duration of the constant-velocity move back.",
        unit="s",
        low=MIN_DURATION_S,
        high=3600.0,
    ),
    _p(
        "trajectory",
        "hold_s",
        3.0,
        "Rest at the start position after the return.",
        unit="s",
        low=0.0,
        high=3600.0,
    ),
    _p(
        "trajectory",
        "blend_s",
        0.0,
        "Constant-acceleration blend at each corner (0: sharp corners, as in the paper; "
        "else at least 1e-6 s).",
        unit="s",
        low=0.0,
        high=3600.0,
    ),
)


def _widest(ranges: list[Interval]) -> Interval:
    """The interval that holds every one of ``ranges`` (the table's bound on a registry input)."""
    return Interval(min(r.low for r in ranges), max(r.high for r in ranges))


#: Tolerance and order bounds of the table: the widest of the registry rows that take them.
_TOLERANCE = _widest([s.tolerance_range for s in SHAPERS.values() if s.tolerance_range])
_ORDER = _widest([s.order_range for s in SHAPERS.values() if s.order_range])
#: Most extra modes of a multi-mode shaper (each one multiplies the impulses and adds its
#: duration; the length is bounded by the scenario's MAX_SHAPER_SAMPLES too).
MAX_EXTRA_MODES = 8

_SHAPER = (
    _p(
        "shaper",
        "type",
        "zv",
        "Shaper type (see `shaped-control shaper --help`); none passes the reference through.",
        choices=tuple(SHAPERS),
    ),
    _p(
        "shaper",
        "wn_rad_s",
        10.0,
        "Natural frequency of the mode to cancel.",
        unit="rad/s",
        low=0.0,
        low_open=True,
        high=1e5,
    ),
    _p("shaper", "zeta", 0.05, "Damping ratio of the mode to cancel.", low=0.0, high=0.999),
    _p(
        "shaper",
        "tolerance",
        0.05,
        "Vibration tolerance of the EI shapers (fraction; each EI type narrows the range).",
        low=_TOLERANCE.low,
        high=_TOLERANCE.high,
    ),
    _p(
        "shaper",
        "order",
        2,
        "Number of derivative constraints of zvdn (0 = ZV, 1 = ZVD).",
        low=int(_ORDER.low),
        high=int(_ORDER.high),
    ),
    _p(
        "shaper",
        "extra_modes_wn_rad_s",
        (),
        "Natural frequencies of further modes, each shaped with the same type and convolved "
        "with the design for wn_rad_s (multi-mode; see `shaped-control modes`).",
        unit="rad/s",
        low=0.0,
        low_open=True,
        high=1e5,
        max_items=MAX_EXTRA_MODES,
    ),
    _p(
        "shaper",
        "extra_modes_zeta",
        (),
        "Damping ratios of the further modes, one per extra_modes_wn_rad_s.",
        low=0.0,
        high=0.999,
        max_items=MAX_EXTRA_MODES,
    ),
    _p(
        "shaper",
        "si_width",
        0.4,
        "Band of the si shaper: V <= tolerance for wn_rad_s (1 +- si_width/2).",
        low=SHAPERS["si"].width_range.low,
        high=SHAPERS["si"].width_range.high,
    ),
    _p(
        "shaper",
        "si_zeta_spread",
        0.0,
        "Band of the si shaper in damping: V <= tolerance for zeta +- si_zeta_spread (>= 0).",
        low=SHAPERS["si"].spread_range.low,
        high=SHAPERS["si"].spread_range.high,
    ),
    _p(
        "shaper",
        "placement",
        "modal",
        "How an impulse between two samples is split between them: modal keeps its "
        "vibration at the mode (V = 0 on the grid), linear its sum and time.",
        choices=PLACEMENTS,
    ),
)

_CONTROLLER = (
    _p(
        "controller",
        "type",
        "pid",
        "Feedback law: pid or smc.",
        choices=("pid", "smc"),
        read_only=True,
    ),
    _p(
        "controller",
        "umax_n",
        75.0,
        "Actuator limit: the effort is always within +-umax_n.",
        unit="N",
        low=0.0,
        low_open=True,
        high=1e6,
    ),
    _p("controller", "kp", 238.0, "PID proportional gain.", unit="N/m", low=0.0, high=1e9),
    _p("controller", "ki", 186.0, "PID integral gain.", unit="N/(m s)", low=0.0, high=1e9),
    _p("controller", "kd", 28.0, "PID derivative gain.", unit="N s/m", low=0.0, high=1e9),
    _p(
        "controller",
        "derivative_on",
        "error",
        "PID derivative of the error or of the measurement only (no kick on reference corners).",
        choices=("error", "measurement"),
    ),
    _p(
        "controller",
        "derivative_filter_s",
        0.0,
        "Time constant of the first-order filter on the derivative term (0: none).",
        unit="s",
        low=0.0,
        high=10.0,
    ),
    _p(
        "controller",
        "integral_limit_n",
        75.0,
        "Clamp of the integral term's force.",
        unit="N",
        low=0.0,
        high=1e6,
    ),
    _p(
        "controller",
        "smc_lambda",
        1000.0,
        "SMC sliding-surface slope lambda (eq. 9).",
        unit="1/s",
        low=0.0,
        low_open=True,
        high=1e6,
    ),
    _p(
        "controller",
        "smc_eta",
        0.001,
        "SMC reaching margin eta (eq. 12).",
        unit="N",
        low=0.0,
        high=1e6,
    ),
    _p(
        "controller",
        "smc_boundary_layer",
        0.01,
        "SMC boundary layer Phi (sat(s/Phi)).",
        unit="m/s",
        low=0.0,
        low_open=True,
        high=1e3,
    ),
    _p(
        "controller",
        "smc_switching",
        "sat",
        "SMC switching function: sat (boundary layer) or sign (pure switching, chatters).",
        choices=("sat", "sign"),
    ),
    _p(
        "controller",
        "smc_m1_bounds_kg",
        (2.0, 8.0),
        "Known range of m1 (Table II); the midpoint is m1_bar.",
        unit="kg",
        low=0.0,
        low_open=True,
        high=1e6,
    ),
    _p(
        "controller",
        "smc_k1_bounds_n_m",
        (1.0, 10.0),
        "Known range of k1 (Table II).",
        unit="N/m",
        low=0.0,
        high=1e9,
    ),
    _p(
        "controller",
        "smc_b1_bounds_n_s_m",
        (0.5, 1.3),
        "Known range of b1 (Table II).",
        unit="N s/m",
        low=0.0,
        high=1e9,
    ),
    _p(
        "controller",
        "timeout_s",
        0.1,
        "Realtime mode: zero effort if the state or the reference is older than this.",
        unit="s",
        low=0.0,
        low_open=True,
        high=60.0,
    ),
    _p(
        "controller",
        "trigger",
        "measured",
        "Realtime mode: step on each fresh measured state (measured: one effort per plant "
        "tick; the timer steps only when no state came since its last tick) or on the "
        "controller's own timer at the control period (timer).",
        choices=("measured", "timer"),
        read_only=True,
    ),
)

_PLANT = (
    _p(
        "plant",
        "m1_kg",
        5.0,
        "Mass 1 (measured).",
        unit="kg",
        low=0.0,
        low_open=True,
        high=1e6,
        read_only=True,
    ),
    _p(
        "plant",
        "m2_kg",
        0.1,
        "Mass 2 (the unobservable mode).",
        unit="kg",
        low=0.0,
        low_open=True,
        high=1e6,
        read_only=True,
    ),
    _p(
        "plant",
        "k1_n_m",
        5.5,
        "Spring from ground to mass 1.",
        unit="N/m",
        low=0.0,
        high=1e9,
        read_only=True,
    ),
    _p(
        "plant",
        "k2_n_m",
        10.0,
        "Spring between the masses.",
        unit="N/m",
        low=0.0,
        low_open=True,
        high=1e9,
        read_only=True,
    ),
    _p(
        "plant",
        "b1_n_s_m",
        0.9,
        "Damper from ground to mass 1.",
        unit="N s/m",
        low=0.0,
        high=1e9,
        read_only=True,
    ),
    _p(
        "plant",
        "b2_n_s_m",
        0.1,
        "Damper between the masses.",
        unit="N s/m",
        low=0.0,
        high=1e9,
        read_only=True,
    ),
    _p(
        "plant",
        "umax_n",
        75.0,
        "Actuator limit of the plant: any effort is clamped to +-umax_n before it acts.",
        unit="N",
        low=0.0,
        low_open=True,
        high=1e6,
        read_only=True,
    ),
    _p(
        "plant",
        "initial_position_m",
        0.0,
        "Position of both masses at rest when the run starts.",
        unit="m",
        low=-100.0,
        high=100.0,
        read_only=True,
    ),
    _p(
        "plant",
        "substeps",
        1,
        "Integration sub-steps per control period (exact ZOH each).",
        low=1,
        high=1000,
        read_only=True,
    ),
    _p(
        "plant",
        "noise_pos_m",
        0.0,
        "Std of Gaussian noise on the measured x1.",
        unit="m",
        low=0.0,
        high=1e3,
        read_only=True,
    ),
    _p(
        "plant",
        "noise_vel_m_s",
        0.0,
        "Std of Gaussian noise on the measured v1.",
        unit="m/s",
        low=0.0,
        high=1e3,
        read_only=True,
    ),
    _p(
        "plant",
        "resolution_m",
        0.0,
        "Quantisation step of the measured x1 (0: none).",
        unit="m",
        low=0.0,
        high=1e3,
        read_only=True,
    ),
    _p(
        "plant",
        "resolution_m_s",
        0.0,
        "Quantisation step of the measured v1 (0: none).",
        unit="m/s",
        low=0.0,
        high=1e3,
        read_only=True,
    ),
    _p("plant", "seed", 0, "Seed of the sensor noise.", low=0, high=2**31 - 1, read_only=True),
    _p(
        "plant",
        "imu_enabled",
        False,
        "Publish an accelerometer on the tool (mass 2) on /plant/imu (commissioning).",
        read_only=True,
    ),
    _p(
        "plant",
        "imu_noise_m_s2",
        0.0,
        "Std of Gaussian noise on the tool's measured acceleration.",
        unit="m/s^2",
        low=0.0,
        high=1e3,
        read_only=True,
    ),
    _p(
        "plant",
        "duration_s",
        0.0,
        "Lockstep: stop after this much sim time (0: when the "
        "trajectory is done and the plant has settled).",
        unit="s",
        low=0.0,
        high=1e6,
        read_only=True,
    ),
    _p(
        "plant",
        "step_timeout_s",
        1.0,
        "Lockstep: warn and re-send the state when the effort for a step has not arrived "
        "within this wall time (the plant keeps waiting). Realtime: an effort older than "
        "this counts as zero (actuator watchdog). At least one control period.",
        unit="s",
        low=1e-6,  # the shortest control period; build_plant: at least the plant's own
        high=3600.0,
    ),
)

#: Every parameter, shared ones listed once (node "*").
PARAMETERS: tuple[ParamSpec, ...] = _SHARED + _TRAJECTORY + _SHAPER + _CONTROLLER + _PLANT


#: The recorder's parameters (a node outside the loop, not in the table above; all
#: read-only): name: (default, description, valid values).
RECORDER_PARAMETERS: dict[str, tuple[Any, str, str]] = {
    "topics": (
        None,
        "topics to record (unset: see topic_regex)",
        "topic names",
    ),
    "topic_regex": (
        "",
        "record topics fully matching this regex; both empty: all topics but /rosout and "
        "/parameter_events",
        "a Python regular expression",
    ),
    "output_dir": ("runs", "directory that receives the bag directory", "a directory"),
    "run_name": (
        "",
        "bag directory name; empty: run_YYYYmmdd_HHMMSS (UTC)",
        "one directory name: no '/', not '.' or '..'",
    ),
    "compression": ("none", "chunk compression", "one of none / zstd / lz4"),
    "split_size_mb": (0.0, "start a new file at this size, MB; 0: never", "0 or x >= 1"),
    "split_duration_s": (0.0, "start a new file after this duration, s; 0: never", "0 or x >= 1"),
    "queue_depth": (
        1000,
        "history depth of a best-effort subscription (reliable ones keep every message)",
        "integer x > 0",
    ),
    "discovery_period_s": (0.2, "period of the topic discovery, s", "x > 0"),
    "flush_period_s": (1.0, "write the chunk in progress at least this often, s", "x > 0"),
}


def node_parameters(node: str) -> tuple[ParamSpec, ...]:
    """The parameters that ``node`` declares: the shared ones, then its own."""
    if node not in NODES:
        raise ConfigError(
            f"node={node!r} is not a node of the graph: expected one of " + ", ".join(NODES)
        )
    shared = tuple(ParamSpec(**{**spec.__dict__, "node": node}) for spec in _SHARED)
    return shared + tuple(spec for spec in PARAMETERS if spec.node == node)


def parameter(node: str, name: str) -> ParamSpec:
    """The row of the table for ``node``'s parameter ``name`` (a shared one under any node)."""
    for spec in PARAMETERS:
        if spec.name == name and (spec.node == node or spec.shared):
            return spec
    raise ConfigError(f"{node}.{name} is not a parameter of the table{suggest(name, _NAMES)}")


NodeValues = dict[str, ParamValue]
#: Parameters that rclpy itself declares on every node, all booleans; a params file may
#: set them for any node, and rclpy refuses (with a traceback) a value of another type.
ROS_NATIVE = frozenset({"use_sim_time", "start_type_description_service"})


def check_ros_native(where: str, name: str, value: Any) -> None:
    """Raise ConfigError if ``name`` is a ROS-native parameter and ``value`` not a boolean."""
    if name in ROS_NATIVE and not isinstance(value, bool):
        raise ConfigError(
            f"{where}{name}={shown(value)} is not a boolean: ROS declares {name} as one; "
            "expected true or false"
        )


def suggest(name: str, names: Iterable[str]) -> str:
    """``; did you mean kp?`` for the closest of ``names`` to ``name`` ('' if none is close)."""
    close = difflib.get_close_matches(name, sorted(names), n=2, cutoff=0.6)
    return "; did you mean " + " or ".join(close) + "?" if close else ""


_NAMES = frozenset(spec.name for spec in PARAMETERS)


def graph_parameter_names() -> set[str]:
    """Every parameter name that a node of the loop declares."""
    return {spec.name for node in NODES for spec in node_parameters(node)}


def resolve(sections: Mapping[str, Any] | None = None) -> dict[str, NodeValues]:
    """Validated values for every node from a params-file mapping (ROS 2 layout).

    ``sections`` is what a ``--params-file`` YAML holds: ``{node: {"ros__parameters": {...}}}``,
    with ``/**`` applying to every node. Missing values take their defaults, unknown names
    and bad values raise ConfigError naming the node and parameter. A name in ``/**`` must
    be a parameter of at least one node (else a typo there would run the default).
    """
    sections = dict(sections or {})
    unknown = set(map(str, sections)) - set(NODES) - {WILDCARD} - OTHER_SECTIONS
    if unknown:
        first = sorted(unknown)[0]
        raise ConfigError(
            f"section {shown(first)} is not a node of the graph: expected "
            + ", ".join((WILDCARD, *NODES, *sorted(OTHER_SECTIONS)))
            + suggest(first.rpartition("/")[2], (*NODES, *OTHER_SECTIONS))
        )
    common = _section_values(sections, WILDCARD)
    _check_wildcard(common)
    resolved: dict[str, NodeValues] = {}
    for node in NODES:
        given = {**common, **_section_values(sections, node)}
        specs = {spec.name: spec for spec in node_parameters(node)}
        own = {key: value for key, value in given.items() if key in specs}
        for name, value in _section_values(sections, node).items():
            check_ros_native(f"{node}.", name, value)
        stray = set(_section_values(sections, node)) - set(specs) - ROS_NATIVE
        if stray:
            name = sorted(stray)[0]
            raise ConfigError(
                f"{node}.{clip(name)} is not a parameter of {node}: expected one of "
                + ", ".join(sorted(specs))
                + suggest(name, specs)
            )
        resolved[node] = {
            name: spec.coerce(own.get(name, spec.default)) for name, spec in specs.items()
        }
    for spec in _SHARED:
        _require_one_value(resolved, spec.name)
    return resolved


def _check_wildcard(common: Mapping[str, Any]) -> None:
    """Refuse a ``/**`` name that no node of the graph declares, or a bad ROS-native value."""
    known = graph_parameter_names()
    for name, value in common.items():
        check_ros_native(f"{WILDCARD}: ", name, value)
        if name not in known and name not in ROS_NATIVE:
            raise ConfigError(
                f"no node of the graph has a parameter {clip(name)}{suggest(name, known)} (a "
                f"name in '{WILDCARD}' or in -p name:=value is set for every node; a "
                "recorder parameter goes in a 'recorder:' section or -p recorder:name:=value)"
            )


def _require_one_value(resolved: Mapping[str, NodeValues], name: str) -> None:
    """Refuse a shared parameter (mode, control period) that differs between nodes."""
    values = {node: resolved[node][name] for node in NODES}
    if len(set(values.values())) > 1:
        listed = ", ".join(f"{node}={value!r}" for node, value in values.items())
        raise ConfigError(
            f"{name} differs between nodes ({listed}): the graph runs on one; "
            f"set it once, in the '{WILDCARD}' section"
        )


class Strictness(enum.Enum):
    """How the reader of a ``ros__parameters`` section treats one that is not such a section."""

    #: Anything else reads as no values: for mappings that were checked already.
    LENIENT = "lenient"
    #: The parameter table's rule: exactly one key, ``ros__parameters``; empty reads as {}.
    TABLE = "table"
    #: rcl's rule for a file: a section without the key is a namespace (read as None).
    RCL = "rcl"


def ros_parameters(
    section: Any, name: str, strictness: Strictness, where: str = ""
) -> dict[str, Any] | None:
    """The one reader of a params-file section's ``ros__parameters``, at ``strictness``.

    ``name`` is the section's (node's) name and ``where`` says which file, for the errors
    (``RCL``); None only under ``RCL``, for a namespace that holds sections of its own.
    """
    if strictness is Strictness.LENIENT:
        inner = section.get(ROS_PARAMETERS) if isinstance(section, Mapping) else None
        return dict(inner) if isinstance(inner, Mapping) else {}
    if strictness is Strictness.RCL:
        return _rcl_parameters(section, name, where)
    if section is None:
        return {}
    if not isinstance(section, Mapping) or set(section) != {ROS_PARAMETERS}:
        found = ", ".join(map(str, section)) if isinstance(section, Mapping) else repr(section)
        raise ConfigError(
            f"section {name!r} must hold exactly one key, '{ROS_PARAMETERS}' (found: {clip(found)})"
        )
    values = section[ROS_PARAMETERS]
    if values is None:
        return {}
    if not isinstance(values, Mapping):
        raise ConfigError(f"section {name!r}: '{ROS_PARAMETERS}' must map names to values")
    return dict(values)


def _rcl_parameters(section: Any, name: str, where: str) -> dict[str, Any] | None:
    """``ros_parameters`` under rcl's rule: the values, or None for a namespace."""
    expected = f"expected {clip(name)}: {ROS_PARAMETERS}: {{name: value, ...}}"
    if not isinstance(section, Mapping) or not section:
        raise ConfigError(
            f"{where}: section {clip(name)!r} has no '{ROS_PARAMETERS}' mapping: {expected}"
        )
    if ROS_PARAMETERS not in section:
        return None
    if len(section) > 1:
        other = next(str(key) for key in section if key != ROS_PARAMETERS)
        raise ConfigError(
            f"{where}: section {clip(name)!r} has {clip(other)!r} beside "
            f"'{ROS_PARAMETERS}': {expected}"
        )
    values = section[ROS_PARAMETERS]
    if not isinstance(values, Mapping):
        raise ConfigError(
            f"{where}: '{ROS_PARAMETERS}' of section {clip(name)!r} is not a mapping "
            f"of names to values: {expected}"
        )
    return dict(values)


def _section_values(sections: Mapping[str, Any], node: str) -> dict[str, Any]:
    """The values of ``node``'s section of a params-file mapping, by the table's rule."""
    values = ros_parameters(sections.get(node), node, Strictness.TABLE)
    assert values is not None  # only RCL reads a namespace
    return values
