"""A scenario: everything one run needs, built from the parameter table's values.

The same builders serve the offline simulator and the ROS nodes: a node passes its own
section's values to ``build_*``, the simulator passes every section through
``Scenario.from_values``. The Scenario also answers the questions every consumer of a run
asks (the simulator, the composed graph, the plant node, the bag analysis): when the run
ends, which actuator limit applies and how time is kept. Params files are read by
``shaped_control.config``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, TypeVar

import numpy as np

from shaped_control.core.controllers import (
    Bounds,
    ControllerConfig,
    PIDGains,
    SMCParams,
    Switching,
)
from shaped_control.core.discrete import DiscreteShaper, discretize
from shaped_control.core.errors import ConfigError
from shaped_control.core.imu import ImuModel
from shaped_control.core.parameters import NODES, NodeValues, TimeModel, resolve
from shaped_control.core.plant import SensorModel, TwoMassParams
from shaped_control.core.shapers import Shaper, convolve_shapers, design_shaper
from shaped_control.core.trajectory import RampWaitReturn
from shaped_control.wire import NS_PER_S

T = TypeVar("T")
#: Settled: every speed (m/s) and the spring extension x2 - x1 (m) below this.
SETTLED_TOLERANCE = 1e-3
#: Longest sim time (s) to wait for the plant to settle after the shaped trajectory ends.
MAX_SETTLE_S = 30.0

# What a run may cost. A value inside its range can still ask for too much (a ZV shaper for
# wn_rad_s = 1e-6 lasts 3e6 s: 3e9 samples of history at 1 ms), so the builders check the
# cost, before anything is allocated, on every path: simulator, graph, node, runtime change.
#: Samples of history of a discrete shaper (duration / control period + 1). The streaming
#: shaper keeps about 60 bytes per sample and impulse: 100,000 samples are 6-250 MB.
MAX_SHAPER_SAMPLES = 100_000
#: Control periods of the reference (the trajectory's duration / control period).
MAX_TRAJECTORY_STEPS = 500_000
#: Control periods of a whole run, the settle tail included: more than an hour at 1 kHz
#: (the long-run check). The simulator keeps about 120 bytes a step (600 MB here), the
#: graph's history at most its last million steps, and the graph runs 1,000-2,600 steps/s.
MAX_RUN_STEPS = 5_000_000
#: Integration sub-steps of a whole run (steps x substeps; about 4 us each).
MAX_PLANT_SUBSTEPS = 100_000_000


def period_ns(dt_s: float) -> int:
    """The control period in whole nanoseconds (sim time steps by integers, never drifts)."""
    ns = round(dt_s * NS_PER_S)
    if ns <= 0 or abs(ns - dt_s * NS_PER_S) > 1e-6 * NS_PER_S * dt_s:
        raise ConfigError(f"control_period_s={dt_s!r} is not a whole number of nanoseconds")
    return ns


def steps_for(duration_s: float, dt_s: float) -> int:
    """Whole control periods that cover ``duration_s`` (a hair of rounding forgiven)."""
    return math.ceil(duration_s / dt_s - 1e-9)


def fixed_steps(duration_s: float, dt_s: float) -> int:
    """Steps of a run of fixed ``duration_s`` (plant parameter); 0: it ends when settled."""
    return steps_for(duration_s, dt_s) if duration_s else 0


def is_settled(state: np.ndarray, tolerance: float = SETTLED_TOLERANCE) -> np.ndarray:
    """Whether the masses are at rest with the spring relaxed: |v1|, |v2|, |x2 - x1| < tol."""
    x = np.asarray(state, dtype=float)
    worst = np.maximum(
        np.maximum(np.abs(x[..., 1]), np.abs(x[..., 3])), np.abs(x[..., 2] - x[..., 0])
    )
    return worst < tolerance


def run_complete(
    steps_done: int, min_steps: int, state: np.ndarray, *, until_settled: bool, dt_s: float
) -> bool:
    """The end rule of every run: ``min_steps`` done, then settled (or timed out).

    ``state`` is the plant's state after ``steps_done`` steps (one per batch element).
    """
    if steps_done < min_steps:
        return False
    if not until_settled:
        return True
    timed_out = steps_done >= min_steps + steps_for(MAX_SETTLE_S, dt_s)
    return timed_out or bool(np.all(is_settled(state)))


def missing_nodes(values: Mapping[str, object]) -> list[str]:
    """The loop nodes whose values ``values`` (``{node: {name: value}}``) does not hold."""
    return [node for node in NODES if not isinstance(values.get(node), Mapping)]


def _from_values(kind: type[T], values: NodeValues) -> T:
    """Build the dataclass ``kind`` from the parameters that carry its field names."""
    return kind(**{field.name: values[field.name] for field in fields(kind)})


def _count(n: int) -> str:
    """A count for a message: exact while short, else in scientific notation."""
    return str(n) if n < 10**12 else f"{n:.3e}"


def require_shaper_samples(shaper: Shaper, dt_s: float) -> int:
    """The samples of history ``shaper`` needs at period ``dt_s``; ConfigError if too many."""
    samples = steps_for(shaper.duration_s, dt_s) + 1
    if samples > MAX_SHAPER_SAMPLES:
        mode = f" for wn_rad_s={shaper.modes[0].wn_rad_s:g}" if shaper.modes else ""
        if len(shaper.modes) > 1:
            extra = ", ".join(f"{m.wn_rad_s:g}" for m in shaper.modes[1:])
            mode += f" and extra_modes_wn_rad_s=[{extra}]"
        raise ConfigError(
            f"the {shaper.name} shaper{mode} lasts {shaper.duration_s:.4g} s, "
            f"{_count(samples)} samples of control_period_s={dt_s:g}: at most "
            f"{MAX_SHAPER_SAMPLES} (the shaper keeps that much history); raise wn_rad_s or "
            "control_period_s, or lower the order"
        )
    return samples


def require_trajectory_steps(trajectory: RampWaitReturn, dt_s: float) -> int:
    """The control periods ``trajectory`` lasts at ``dt_s``; ConfigError if too many."""
    steps = steps_for(trajectory.duration_s, dt_s)
    if steps > MAX_TRAJECTORY_STEPS:
        raise ConfigError(
            f"the trajectory lasts {trajectory.duration_s:.6g} s (start_delay_s + ramp_s + "
            f"wait_s + return_s + hold_s), {_count(steps)} steps of control_period_s={dt_s:g}: "
            f"at most {MAX_TRAJECTORY_STEPS}; shorten it or raise control_period_s"
        )
    return steps


def require_run_steps(steps: int, substeps: int, what: str, dt_s: float) -> None:
    """Raise ConfigError if a run of ``steps`` periods (``what`` says why) costs too much."""
    if steps > MAX_RUN_STEPS:
        raise ConfigError(
            f"the run may last {_count(steps)} steps ({what}, at control_period_s={dt_s:g}): "
            f"at most {MAX_RUN_STEPS}; raise control_period_s, shorten the trajectory or set a "
            "shorter plant.duration_s"
        )
    if steps * substeps > MAX_PLANT_SUBSTEPS:
        raise ConfigError(
            f"the run may take {_count(steps * substeps)} integration sub-steps "
            f"({_count(steps)} steps of "
            f"control_period_s={dt_s:g} x plant.substeps={substeps}): at most "
            f"{MAX_PLANT_SUBSTEPS}; lower plant.substeps or raise control_period_s"
        )


def build_trajectory(values: NodeValues) -> RampWaitReturn:
    """The reference of the trajectory node's section (at most MAX_TRAJECTORY_STEPS long)."""
    trajectory = _from_values(RampWaitReturn, values)
    require_trajectory_steps(trajectory, values["control_period_s"])
    return trajectory


def build_shaper(values: NodeValues) -> Shaper:
    """The continuous-time shaper of the shaper node's section (MAX_SHAPER_SAMPLES at most).

    With extra modes (``extra_modes_wn_rad_s``, ``extra_modes_zeta``) each is designed with
    the same type and convolved with the primary design: a multi-mode shaper (type ``none``
    passes the reference through whatever the modes). Designing is cheap at any wn; the
    length is checked here, before a discrete or streaming shaper allocates its history.
    """
    name = str(values["type"])
    order = int(values["order"]) if name == "zvdn" else None

    def design(wn_rad_s: float, zeta: float) -> Shaper:
        return design_shaper(
            name,
            wn_rad_s,
            zeta,
            tolerance=values["tolerance"],
            order=order,
            si_width=values["si_width"],
            si_zeta_spread=values["si_zeta_spread"],
        )

    shaper = design(values["wn_rad_s"], values["zeta"])
    extras = _extra_modes(values)
    if extras and name != "none":
        factors = [shaper]
        for index, (wn_rad_s, zeta) in enumerate(extras):
            try:
                factors.append(design(wn_rad_s, zeta))
            except ConfigError as error:
                raise ConfigError(
                    f"shaper extra mode {index} (extra_modes_wn_rad_s[{index}]={wn_rad_s:g}, "
                    f"extra_modes_zeta[{index}]={zeta:g}): {error}"
                ) from None
        shaper = convolve_shapers(*factors)
    require_shaper_samples(shaper, values["control_period_s"])
    return shaper


def _extra_modes(values: NodeValues) -> list[tuple[float, float]]:
    """The (wn_rad_s, zeta) pairs of the further modes of a multi-mode shaper."""
    frequencies, dampings = values["extra_modes_wn_rad_s"], values["extra_modes_zeta"]
    if len(frequencies) != len(dampings):
        raise ConfigError(
            f"shaper.extra_modes_wn_rad_s has {len(frequencies)} values and "
            f"shaper.extra_modes_zeta has {len(dampings)}: expected one damping ratio per "
            "frequency (set both together, e.g. with set_parameters_atomically)"
        )
    return list(zip(frequencies, dampings, strict=True))


def build_discrete_shaper(values: NodeValues) -> DiscreteShaper:
    """The shaper of the shaper node's section, realised at the control period."""
    return discretize(build_shaper(values), values["control_period_s"], values["placement"])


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
    """The plant parameters of the plant node's section; a fixed duration's cost is checked.

    ``step_timeout_s`` must be at least one control period: a shorter watchdog would call
    every step late (and, in realtime, void every effort).
    """
    dt_s = values["control_period_s"]
    if values["step_timeout_s"] < dt_s:
        raise ConfigError(
            f"plant.step_timeout_s={values['step_timeout_s']!r} is out of range: expected "
            f"step_timeout_s >= control_period_s ({dt_s:g} s, one control period)"
        )
    fixed = fixed_steps(values["duration_s"], dt_s)
    if fixed:
        require_run_steps(fixed, int(values["substeps"]), "plant.duration_s", dt_s)
    return _from_values(TwoMassParams, values)


def build_sensor(values: NodeValues) -> SensorModel:
    """The sensor model of the plant node's section."""
    return _from_values(SensorModel, values)


def build_imu(values: NodeValues) -> ImuModel:
    """The accelerometer on the tool of the plant node's section (off by default)."""
    return _from_values(ImuModel, values)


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
    time_model: TimeModel = TimeModel.LOCKSTEP
    imu: ImuModel = field(default_factory=ImuModel)  # an accelerometer on the tool
    placement: str = "modal"  # how the shaper's impulses are put on the grid (PLACEMENTS)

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
            time_model=TimeModel(plant["mode"]),
            imu=build_imu(plant),
            placement=values["shaper"]["placement"],
        )

    @classmethod
    def from_params(cls, sections: Mapping[str, Any] | None = None) -> Scenario:
        """Build from a params-file mapping (``{node: {"ros__parameters": {...}}}``)."""
        return cls.from_values(resolve(sections))

    @classmethod
    def from_node_values(cls, values: Mapping[str, Mapping[str, Any]]) -> Scenario:
        """Build from every node's stored values (``{node: {name: value}}``, e.g. a bag's).

        Each value is checked by the parameter table again, so stored values of the wrong
        type or range are refused with the node and parameter named.
        """
        missing = missing_nodes(values)
        if missing:
            raise ConfigError(
                "the values lack the node(s) "
                + ", ".join(missing)
                + ": expected the values of "
                + ", ".join(NODES)
            )
        return cls.from_params({node: {"ros__parameters": dict(values[node])} for node in NODES})

    @property
    def period_ns(self) -> int:
        """The control period in nanoseconds."""
        return period_ns(self.dt_s)

    @property
    def planned_end_s(self) -> float:
        """When the shaped trajectory ends (s): the reference's length plus the shaper's."""
        return self.trajectory.duration_s + self.shaper.duration_s

    @property
    def n_steps(self) -> int:
        """Control periods in the run: the fixed duration, or at least the shaped trajectory."""
        return fixed_steps(self.duration_s, self.dt_s) or steps_for(self.planned_end_s, self.dt_s)

    @property
    def until_settled(self) -> bool:
        """Whether the run goes on after n_steps until the plant has settled."""
        return not self.duration_s

    @property
    def max_steps(self) -> int:
        """The most control periods the run can take: n_steps, then the settle time-out."""
        return self.n_steps + (steps_for(MAX_SETTLE_S, self.dt_s) if self.until_settled else 0)

    def check_cost(self) -> None:
        """Raise ConfigError if the run may cost more than the MAX_* bounds allow.

        The builders bound each part (a runtime change is checked by its node); this bounds
        the whole run before it starts, the settle time-out and the plant's sub-steps included.
        """
        require_shaper_samples(self.shaper, self.dt_s)
        require_trajectory_steps(self.trajectory, self.dt_s)
        if self.until_settled:
            what = (
                f"trajectory {self.trajectory.duration_s:g} s + shaper "
                f"{self.shaper.duration_s:.4g} s + up to {MAX_SETTLE_S:g} s to settle"
            )
        else:
            what = "plant.duration_s"
        require_run_steps(self.max_steps, self.substeps, what, self.dt_s)

    @property
    def warnings(self) -> list[str]:
        """What runs but is likely not what was meant, one sentence each."""
        found = []
        shaper_s, wait_s = self.shaper.duration_s, self.trajectory.wait_s
        if shaper_s > wait_s:
            found.append(
                f"the {self.shaper.name} shaper lasts {shaper_s:.3f} s, longer than the wait at "
                f"the target (trajectory.wait_s={wait_s:g} s): the shaped move does not reach "
                "the target before the return starts"
            )
        return found

    def is_complete(self, steps_done: int, state: np.ndarray) -> bool:
        """Whether the run is over after ``steps_done`` steps with the plant in ``state``."""
        return run_complete(
            steps_done, self.n_steps, state, until_settled=self.until_settled, dt_s=self.dt_s
        )

    @property
    def umax_n(self) -> float:
        """The effective actuator limit (N): the tighter of the controller's and the plant's."""
        return min(self.controller.umax_n, self.actuator_limit_n)
