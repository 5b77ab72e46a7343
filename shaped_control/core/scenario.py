"""A scenario: everything one run needs, built from the parameter table's values.

The same builders serve the offline simulator and the ROS nodes: a node passes its own
section's values to ``build_*``, the simulator passes every section through
``Scenario.from_values``. Scenario files (config/*.yaml, ROS 2 params-file layout) load with
``load_scenario_file``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, TypeVar

from shaped_control.core.controllers import (
    Bounds,
    ControllerConfig,
    PIDGains,
    SMCParams,
    Switching,
)
from shaped_control.core.discrete import DiscreteShaper, discretize
from shaped_control.core.errors import ConfigError
from shaped_control.core.parameters import NodeValues, resolve
from shaped_control.core.plant import SensorModel, TwoMassParams
from shaped_control.core.shapers import Shaper, design_shaper
from shaped_control.core.trajectory import RampWaitReturn

NS_PER_S = 1_000_000_000
T = TypeVar("T")


def period_ns(dt_s: float) -> int:
    """The control period in whole nanoseconds (sim time steps by integers, never drifts)."""
    ns = round(dt_s * NS_PER_S)
    if ns <= 0 or abs(ns - dt_s * NS_PER_S) > 1e-6 * NS_PER_S * dt_s:
        raise ConfigError(f"control_period_s={dt_s!r} is not a whole number of nanoseconds")
    return ns


def steps_for(duration_s: float, dt_s: float) -> int:
    """Whole control periods that cover ``duration_s`` (a hair of rounding forgiven)."""
    return math.ceil(duration_s / dt_s - 1e-9)


def _from_values(kind: type[T], values: NodeValues) -> T:
    """Build the dataclass ``kind`` from the parameters that carry its field names."""
    return kind(**{field.name: values[field.name] for field in fields(kind)})


def build_trajectory(values: NodeValues) -> RampWaitReturn:
    """The reference of the trajectory node's section."""
    return _from_values(RampWaitReturn, values)


def build_shaper(values: NodeValues) -> Shaper:
    """The continuous-time shaper of the shaper node's section."""
    name = str(values["type"])
    order = int(values["order"]) if name == "zvdn" else None
    return design_shaper(
        name, values["wn_rad_s"], values["zeta"], tolerance=values["tolerance"], order=order
    )


def build_discrete_shaper(values: NodeValues) -> DiscreteShaper:
    """The shaper of the shaper node's section, realised at the control period."""
    return discretize(build_shaper(values), values["control_period_s"])


def build_controller(values: NodeValues) -> ControllerConfig:
    """The PID gains or SMC parameters of the controller node's section.

    Both sets are built, so a bad value of the law that is not active is refused too
    (it would fail the day the file runs with the other type).
    """
    pid = _from_values(PIDGains, values)
    smc = SMCParams(
        smc_lambda=values["smc_lambda"],
        eta=values["smc_eta"],
        boundary_layer=values["smc_boundary_layer"],
        switching=Switching(values["smc_switching"]),
        m1_kg=Bounds(*values["smc_m1_bounds_kg"]),
        k1_n_m=Bounds(*values["smc_k1_bounds_n_m"]),
        b1_n_s_m=Bounds(*values["smc_b1_bounds_n_s_m"]),
        umax_n=values["umax_n"],
    )
    return pid if values["type"] == "pid" else smc


def build_plant(values: NodeValues) -> TwoMassParams:
    """The plant parameters of the plant node's section."""
    return _from_values(TwoMassParams, values)


def build_sensor(values: NodeValues) -> SensorModel:
    """The sensor model of the plant node's section."""
    return _from_values(SensorModel, values)


@dataclass(frozen=True)
class Scenario:
    """One run: reference, shaper, feedback, plant, sensor and timing."""

    trajectory: RampWaitReturn
    shaper: Shaper
    controller: ControllerConfig
    plant: TwoMassParams
    sensor: SensorModel
    dt_s: float = 0.001
    substeps: int = 1
    duration_s: float = 0.0  # 0: the shaped trajectory's length, then until settled
    actuator_limit_n: float = 75.0  # the plant clamps any effort to this
    initial_position_m: float = 0.0  # both masses at rest here at t = 0

    @classmethod
    def from_values(cls, values: Mapping[str, NodeValues]) -> Scenario:
        """Build from ``parameters.resolve`` output (one values dict per node)."""
        plant = values["plant"]
        return cls(
            trajectory=build_trajectory(values["trajectory"]),
            shaper=build_shaper(values["shaper"]),
            controller=build_controller(values["controller"]),
            plant=build_plant(plant),
            sensor=build_sensor(plant),
            dt_s=plant["control_period_s"],
            substeps=int(plant["substeps"]),
            duration_s=plant["duration_s"],
            actuator_limit_n=plant["umax_n"],
            initial_position_m=plant["initial_position_m"],
        )

    @classmethod
    def from_params(cls, sections: Mapping[str, Any] | None = None) -> Scenario:
        """Build from a params-file mapping (``{node: {"ros__parameters": {...}}}``)."""
        return cls.from_values(resolve(sections))

    @property
    def period_ns(self) -> int:
        """The control period in nanoseconds."""
        return period_ns(self.dt_s)

    @property
    def n_steps(self) -> int:
        """Control periods in the run: the fixed duration, or at least the shaped trajectory."""
        length = self.duration_s or self.trajectory.duration_s + self.shaper.duration_s
        return steps_for(length, self.dt_s)

    @property
    def until_settled(self) -> bool:
        """Whether the run goes on after n_steps until the plant has settled."""
        return not self.duration_s

    @property
    def umax_n(self) -> float:
        """The effective actuator limit (N): the tighter of the controller's and the plant's."""
        return min(self.controller.umax_n, self.actuator_limit_n)


def _float_resolving_loader() -> type:
    """A SafeLoader that reads 1e5 and 1.5e-3 as floats, as ROS's own YAML parser does.

    PyYAML follows YAML 1.1, where a float needs a dot (``1e5`` would be the string
    "1e5"); rcl's parser (libyaml with YAML 1.2 rules) takes both forms as doubles, so a
    scenario file must mean the same thing to the simulator and to the nodes.
    """
    import re

    import yaml

    class Loader(yaml.SafeLoader):
        pass

    Loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(
            r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
            |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
            |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
            |[-+]?\.(?:inf|Inf|INF)
            |\.(?:nan|NaN|NAN))$""",
            re.VERBOSE,
        ),
        list("-+0123456789."),
    )
    return Loader


def parse_yaml(text: str) -> Any:
    """Parse YAML text with ROS's number rules (see ``_float_resolving_loader``)."""
    import yaml

    return yaml.load(text, Loader=_float_resolving_loader())  # a SafeLoader: no objects


def load_params_file(path: str | Path) -> dict[str, Any]:
    """Read a ROS 2 params file (YAML) into a mapping, with readable errors."""
    import yaml

    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"params file {str(file)!r} cannot be read: {error.strerror}") from None
    try:
        data = parse_yaml(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"params file {str(file)!r} is not valid YAML: {error}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"params file {str(file)!r} must map node names to sections")
    return data


def load_scenario_file(path: str | Path) -> Scenario:
    """The scenario of a params file such as config/pid_zv.yaml."""
    return Scenario.from_params(load_params_file(path))
