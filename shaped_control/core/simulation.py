"""Offline closed-loop simulation: trajectory -> shaper -> controller -> plant.

It follows the lockstep semantics of the node graph exactly. At step k, t_k = k * dt
(integer nanoseconds): the plant's state X_k gives the measurement y_k; the reference r_k
is sampled and shaped to s_k; the controller answers u_k = C(s_k, y_k); only then does the
plant integrate to X_{k+1} with u_k held (zero-order hold).

``simulate_batch`` runs N scenarios in one vectorised loop (for sweeps): they must share
the control period and the kind of controller, and may differ in everything else.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from shaped_control.core.controllers import make_controller
from shaped_control.core.discrete import discretize, shape_signal
from shaped_control.core.errors import ConfigError
from shaped_control.core.metrics import RunSignals
from shaped_control.core.plant import Sensor, TwoMassPlant, actuate
from shaped_control.core.scenario import MAX_SETTLE_S, Scenario, run_complete, steps_for
from shaped_control.wire import NS_PER_S


class StateHistory:
    """Positions of both masses from a ``state`` array of rows [x1, v1, x2, v2]."""

    state: np.ndarray

    @property
    def x1(self) -> np.ndarray:
        """Position of mass 1 (m)."""
        return self.state[:, 0]

    @property
    def x2(self) -> np.ndarray:
        """Position of mass 2 (m)."""
        return self.state[:, 2]


@dataclass(frozen=True)
class SimResult(StateHistory):
    """One run, sample k for each row: time, raw and shaped reference, state, effort."""

    t_s: np.ndarray  # (n,)
    reference: np.ndarray  # (n, 3) raw: position, velocity, acceleration
    shaped: np.ndarray  # (n, 3)
    state: np.ndarray  # (n, 4): x1, v1, x2, v2 at t_k (before u_k acts)
    measured: np.ndarray  # (n, 2): x1, v1 as the sensor reported them
    effort_n: np.ndarray  # (n,) the effort applied (the command clamped by the plant)
    command_n: np.ndarray  # (n,) the controller's command before any clamp
    saturated: np.ndarray  # (n,) bool: the command was clipped (controller or plant)
    umax_n: float  # the effective limit: the tighter of controller's and plant's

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
            command_n=self.command_n,
        )


def sample_times_ns(n_steps: int, period_ns: int) -> np.ndarray:
    """Stamps t_k = k * period in integer nanoseconds, as the plant publishes them."""
    return np.arange(n_steps, dtype=np.int64) * period_ns


def simulate(scenario: Scenario, n_steps: int | None = None) -> SimResult:
    """Run one scenario offline; ``n_steps`` fixes the length (default: the end rule)."""
    return simulate_batch([scenario], n_steps)[0]


def simulate_batch(scenarios: Sequence[Scenario], n_steps: int | None = None) -> list[SimResult]:
    """Run several scenarios in one vectorised loop over time; one SimResult each.

    Without ``n_steps`` the batch runs to the end rule of ``run_complete`` for all of them
    (the longest scenario, then until every plant has settled when none fixes a duration).
    """
    if not scenarios:
        raise ConfigError("scenarios is empty: expected at least one scenario")
    first = scenarios[0]
    _require_same(scenarios, "control_period_s", lambda s: s.period_ns)
    _require_same(scenarios, "substeps", lambda s: s.substeps)
    _require_same(scenarios, "the kind of controller", lambda s: type(s.controller))
    batch = len(scenarios)
    dt = first.dt_s
    min_steps = n_steps if n_steps is not None else max(s.n_steps for s in scenarios)
    until_settled = n_steps is None and all(s.until_settled for s in scenarios)
    capacity = min_steps + (steps_for(MAX_SETTLE_S, dt) if until_settled else 0)
    t_s = sample_times_ns(capacity, first.period_ns) / NS_PER_S

    reference = np.stack([s.trajectory.sample(t_s) for s in scenarios])  # (B, n, 3)
    shaped = np.stack(
        [
            shape_signal(discretize(s.shaper, dt), r)
            for s, r in zip(scenarios, reference, strict=True)
        ]
    )
    plant = TwoMassPlant([s.plant for s in scenarios], dt, first.substeps)
    sensors = [Sensor(s.sensor) for s in scenarios]
    controller = make_controller([s.controller for s in scenarios], dt)
    limit = np.array([s.actuator_limit_n for s in scenarios])

    state = np.zeros((batch, 4))
    state[:, [0, 2]] = np.array([s.initial_position_m for s in scenarios])[:, None]
    states = np.empty((batch, capacity, 4))
    measured = np.empty((batch, capacity, 2))
    effort = np.empty((batch, capacity))
    commands = np.empty((batch, capacity))
    saturated = np.empty((batch, capacity), dtype=bool)
    k = 0
    while not run_complete(k, min_steps, state, until_settled=until_settled, dt_s=dt):
        states[:, k] = state
        y = np.stack([sensor.measure(state[b]) for b, sensor in enumerate(sensors)])
        measured[:, k] = y
        command = controller.step(shaped[:, k], y)
        u, clamped = actuate(command, limit)
        effort[:, k] = u
        commands[:, k] = controller.command
        saturated[:, k] = controller.saturated | clamped
        state = plant.step(state, u)
        k += 1
    return [
        SimResult(
            t_s=t_s[:k],
            reference=reference[b, :k],
            shaped=shaped[b, :k],
            state=states[b, :k],
            measured=measured[b, :k],
            effort_n=effort[b, :k],
            command_n=commands[b, :k],
            saturated=saturated[b, :k],
            umax_n=scenarios[b].umax_n,
        )
        for b in range(batch)
    ]


def _require_same(
    scenarios: Sequence[Scenario], what: str, key: Callable[[Scenario], object]
) -> None:
    if any(key(s) != key(scenarios[0]) for s in scenarios):
        raise ConfigError(f"scenarios differ in {what}: a batch needs one")
