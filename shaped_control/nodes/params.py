"""Declare a node's parameters from the one table, and change them at runtime in three stages.

Each parameter gets a statically typed ``ParameterDescriptor`` built from its ``ParamSpec``:
the description with its unit, the range, the choices and read-only. Integers are accepted
for float parameters, in params files and at runtime (``ros2 param set /controller kp 2``),
and stored as floats.

Runtime changes: rclpy runs the pre-set callback, then its own read-only, type and range
checks on what pre-set returned, then on-set, then stores the values and runs post-set.
Pre-set therefore coerces each value with ``ParamSpec.coerce`` (integers become floats),
and a value the table refuses is noted and replaced by the current one, so that rclpy's
checks pass and on-set refuses it with the table's reason: every refusal names the
parameter, the value and why, and a refused set leaves the stored type and value as they
were. On-set merges the new values into the current ones and builds the node's core objects
from the whole set, refusing with the core error message; post-set hands the merged set to
the node to apply.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from shaped_control.core.errors import ConfigError, clip
from shaped_control.core.parameters import (
    NodeValues,
    ParamSpec,
    ParamValue,
    TimeModel,
    node_parameters,
    suggest,
)


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of ``spec``: description with unit, range, choices, read-only.

    Static typing (the type comes from the declared value): with dynamic typing rclpy
    records the type of every attempted value in the descriptor, even one that is refused.
    """
    unit = f" [{spec.unit}]" if spec.unit else ""
    result = ParameterDescriptor(description=spec.description + unit, read_only=spec.read_only)
    constraints = []
    if spec.choices:
        constraints.append("one of: " + ", ".join(spec.choices))
    if spec.low is not None and spec.high is not None:
        if spec.kind is int:
            result.integer_range = [
                IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)
            ]
        elif spec.kind is float:
            result.floating_point_range = [
                FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)
            ]
        low_op = "<" if spec.low_open else "<="
        each = "each value: " if spec.kind is tuple else ""
        constraints.append(f"{each}{spec.low:g} {low_op} {spec.name} <= {spec.high:g}")
    if spec.kind is float or spec.kind is tuple:
        constraints.append("integers are accepted and stored as floats")
    result.additional_constraints = "; ".join(constraints)
    return result


def to_ros(value: ParamValue) -> Any:
    """A value as rclpy's Parameter expects it (tuples become lists)."""
    return list(value) if isinstance(value, tuple) else value


class NodeParameters:
    """The parameters of one node of the graph: declared, validated and kept current.

    ``validate(values)`` builds the node's core objects from a whole set of values and raises
    ConfigError if they are invalid; ``apply(values, changed)`` installs an accepted change.
    The constructor validates the start-up values and raises ConfigError if they are bad.
    ``specs``: the rows of a node outside the graph's table (default: ``role``'s rows).
    """

    def __init__(
        self,
        node: Node,
        role: str,
        validate: Callable[[NodeValues], object],
        apply: Callable[[NodeValues, frozenset[str]], None],
        specs: Iterable[ParamSpec] | None = None,
    ) -> None:
        self._validate = validate
        self._apply = apply
        self._refused: dict[str, str] = {}  # pre-set's refusals, by name, for on-set to return
        rows = node_parameters(role) if specs is None else specs
        self.specs = {spec.name: spec for spec in rows}
        self.values: NodeValues = {name: _declare(node, spec) for name, spec in self.specs.items()}
        validate(self.values)
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    @property
    def mode(self) -> TimeModel:
        """The time model of this node."""
        return TimeModel(self.values["mode"])

    def merged(self, parameters: list[Parameter]) -> NodeValues:
        """The current values with ``parameters`` applied, each coerced by its spec."""
        values = dict(self.values)
        for parameter in parameters:
            spec = self.specs.get(parameter.name)
            if spec is not None:
                values[parameter.name] = spec.coerce(_from_ros(parameter.value))
        return values

    def _pre_set(self, parameters: list[Parameter]) -> list[Parameter]:
        self._refused = {}
        return [self._as_declared_type(parameter) for parameter in parameters]

    def _as_declared_type(self, parameter: Parameter) -> Parameter:
        """``parameter`` coerced by its spec; if refused, noted and replaced by the current value.

        rclpy checks type and range between pre-set and on-set with its own wording, and skips
        on-set when they fail; the current value passes them, so on-set can give our reason.
        """
        spec = self.specs.get(parameter.name)
        if spec is None:
            return parameter
        try:
            value = spec.coerce(_from_ros(parameter.value))
        except ConfigError as error:
            self._refused[parameter.name] = str(error)
            value = self.values[parameter.name]
        return typed_parameter(spec, value)

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        refused, self._refused = self._refused, {}
        reasons = [refused[p.name] for p in parameters if p.name in refused]
        if reasons:
            return SetParametersResult(successful=False, reason=reasons[0])
        try:
            self._validate(self.merged(parameters))
        except ConfigError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _post_set(self, parameters: list[Parameter]) -> None:
        changed = frozenset(p.name for p in parameters if p.name in self.specs)
        if changed:
            self.values = self.merged(parameters)
            self._apply(self.values, changed)


def _declare(node: Node, spec: ParamSpec) -> ParamValue:
    """Declare ``spec`` on ``node`` with its override (from a params file) coerced to its type.

    A provisional, dynamically typed declaration reads the override whatever its type; the
    final declaration stores the coerced value with the real descriptor.
    """
    provisional = node.declare_parameter(
        spec.name, to_ros(spec.default), ParameterDescriptor(dynamic_typing=True)
    )
    value = spec.coerce(_from_ros(provisional.value))
    node.undeclare_parameter(spec.name)
    if spec.kind is tuple and not value:  # an empty list: declare the type, then the value
        node.declare_parameter(
            spec.name, Parameter.Type.DOUBLE_ARRAY, descriptor(spec), ignore_override=True
        )
        node.set_parameters([typed_parameter(spec, value)])
    else:
        node.declare_parameter(spec.name, to_ros(value), descriptor(spec), ignore_override=True)
    return value


def typed_parameter(spec: ParamSpec, value: ParamValue) -> Parameter:
    """``value`` as a Parameter of ``spec``'s ROS type.

    A list is a double array even when empty (rclpy would type ``[]`` as bytes, and
    ``ros2 param set ... "[]"`` as booleans: neither matches the declared type).
    """
    if spec.kind is tuple:
        return Parameter(spec.name, Parameter.Type.DOUBLE_ARRAY, list(value))
    return Parameter(spec.name, value=value)


def _from_ros(value: Any) -> Any:
    """A parameter value as plain Python (arrays become lists)."""
    if isinstance(value, str | bool | int | float) or value is None:
        return value
    return list(value)


def values_as_overrides(values: Mapping[str, Any]) -> list[Parameter]:
    """Parameter overrides for a node from a ``{name: value}`` mapping."""
    return [Parameter(name, value=to_ros(value)) for name, value in values.items()]


def refuse_undeclared(node: Node, known: Iterable[str], shared: Iterable[str] = ()) -> None:
    """Raise ConfigError if ``node`` was given an override for a parameter it does not declare.

    rclpy keeps every override meant for the node (its params-file section, ``/**`` and
    ``-p``) in ``Node._parameter_overrides`` and silently ignores those never declared, so
    a typo would run the default. ``known`` is what the refusal lists as expected;
    ``shared`` are names that a wildcard section may set for other nodes (``/**``).
    ROS-native parameters (use_sim_time, ...) are declared by rclpy and so accepted.
    """
    overrides = getattr(node, "_parameter_overrides", {})
    allowed = set(shared)
    stray = sorted(
        name for name in overrides if not node.has_parameter(name) and name not in allowed
    )
    if stray:
        name, known = node.get_name(), sorted(known)
        raise ConfigError(
            f"{name}.{clip(stray[0])} is not a parameter of {name}: expected one of "
            + ", ".join(known)
            + suggest(stray[0], known)
        )
