"""Offline closed-loop simulation: trajectory -> shaper -> controller -> plant.

It follows the lockstep semantics of the node graph exactly. At step k, t_k = k * dt
(integer nanoseconds): the plant's state X_k gives the measurement y_k; the reference r_k
is sampled and shaped to s_k; the controller answers u_k = C(s_k, y_k); only then does the
plant integrate to X_{k+1} with u_k held (zero-order hold).

``simulate_batch`` runs N scenarios in one vectorised loop (for sweeps): they must share
the control period and the kind of controller, and may differ in everything else.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shaped_control.core.controllers import PIDController, PIDGains, SMCController, SMCParams
from shaped_control.core.discrete import discretize, shape_signal
from shaped_control.core.errors import ConfigError
from shaped_control.core.metrics import RunSignals
from shaped_control.core.plant import Sensor, TwoMassPlant
from shaped_control.core.scenario import NS_PER_S, Scenario


@dataclass(frozen=True)
class SimResult:
    """One run, sample k for each row: time, raw and shaped reference, state, effort."""

    t_s: np.ndarray  # (n,)
    reference: np.ndarray  # (n, 3) raw: position, velocity, acceleration
    shaped: np.ndarray  # (n, 3)
    state: np.ndarray  # (n, 4): x1, v1, x2, v2 at t_k (before u_k acts)
    measured: np.ndarray  # (n, 2): x1, v1 as the sensor reported them
    effort_n: np.ndarray  # (n,)
    saturated: np.ndarray  # (n,) bool: the command was clipped at umax
    umax_n: float

    @property
    def x1(self) -> np.ndarray:
        """Position of mass 1 (m)."""
        return self.state[:, 0]

    @property
    def x2(self) -> np.ndarray:
        """Position of mass 2 (m)."""
        return self.state[:, 2]

    def signals(self) -> RunSignals:
        """What the metrics need from this run."""
        return RunSignals(
            t_s=self.t_s,
            raw_pos=self.reference[:, 0],
            shaped_pos=self.shaped[:, 0],
            x1=self.x1,
            x2=self.x2,
            effort_n=self.effort_n,
            umax_n=self.umax_n,
        )


def sample_times_ns(n_steps: int, period_ns: int) -> np.ndarray:
    """Stamps t_k = k * period in integer nanoseconds, as the plant publishes them."""
    return np.arange(n_steps, dtype=np.int64) * period_ns


def simulate(scenario: Scenario, n_steps: int | None = None) -> SimResult:
    """Run one scenario offline; ``n_steps`` defaults to the scenario's length."""
    return simulate_batch([scenario], n_steps)[0]


def simulate_batch(scenarios: Sequence[Scenario], n_steps: int | None = None) -> list[SimResult]:
    """Run several scenarios in one vectorised loop over time; one SimResult each."""
    if not scenarios:
        raise ConfigError("scenarios is empty: expected at least one scenario")
    first = scenarios[0]
    if any(s.period_ns != first.period_ns for s in scenarios):
        raise ConfigError("scenarios differ in control_period_s: a batch needs one period")
    kinds = {type(s.controller) for s in scenarios}
    if len(kinds) > 1:
        raise ConfigError("scenarios mix PID and SMC: a batch needs one kind of controller")
    n = n_steps if n_steps is not None else max(s.n_steps for s in scenarios)
    batch = len(scenarios)
    dt = first.dt_s
    t_s = sample_times_ns(n, first.period_ns) / NS_PER_S

    reference = np.stack([s.trajectory.sample(t_s) for s in scenarios])  # (B, n, 3)
    shaped = np.stack(
        [
            shape_signal(discretize(s.shaper, dt), r)
            for s, r in zip(scenarios, reference, strict=True)
        ]
    )
    plant = TwoMassPlant([s.plant for s in scenarios], dt, first.substeps)
    if any(s.substeps != first.substeps for s in scenarios):
        raise ConfigError("scenarios differ in substeps: a batch needs one sub-step count")
    sensors = [Sensor(s.sensor) for s in scenarios]
    controller = _batched_controller([s.controller for s in scenarios], dt, batch)

    state = plant.initial_state()
    for b, s in enumerate(scenarios):
        state[b] = TwoMassPlant(s.plant, dt).initial_state(s.trajectory.start_m)
    states = np.empty((batch, n, 4))
    measured = np.empty((batch, n, 2))
    effort = np.empty((batch, n))
    saturated = np.empty((batch, n), dtype=bool)
    for k in range(n):
        states[:, k] = state
        y = np.stack([sensor.measure(state[b]) for b, sensor in enumerate(sensors)])
        measured[:, k] = y
        u = controller.step(shaped[:, k], y)
        effort[:, k] = u
        saturated[:, k] = controller.saturated
        state = plant.step(state, u)
    return [
        SimResult(
            t_s=t_s,
            reference=reference[b],
            shaped=shaped[b],
            state=states[b],
            measured=measured[b],
            effort_n=effort[b],
            saturated=saturated[b],
            umax_n=scenarios[b].umax_n,
        )
        for b in range(batch)
    ]


def _batched_controller(
    configs: Sequence[PIDGains | SMCParams], dt_s: float, batch: int
) -> PIDController | SMCController:
    """One controller whose parameters are arrays over the batch."""
    first = configs[0]
    fields = [name for name in first.__dataclass_fields__ if _is_numeric(getattr(first, name))]
    varying = {name: np.array([getattr(c, name) for c in configs]) for name in fields}
    others = [n for n in first.__dataclass_fields__ if n not in fields]
    for name in others:
        if any(getattr(c, name) != getattr(first, name) for c in configs):
            raise ConfigError(f"scenarios differ in controller {name}: a batch needs one value")
    merged = first.__class__.__new__(first.__class__)
    for name in first.__dataclass_fields__:
        object.__setattr__(merged, name, varying.get(name, getattr(first, name)))
    if isinstance(first, PIDGains):
        return PIDController(merged, dt_s, batch)
    return SMCController(merged, dt_s, batch)


def _is_numeric(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
