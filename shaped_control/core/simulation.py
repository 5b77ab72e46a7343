"""Offline closed-loop simulation: trajectory -> shaper -> controller -> plant.

It follows the lockstep semantics of the node graph exactly. At step k, t_k = k * dt
(integer nanoseconds): the plant's state X_k gives the measurement y_k; the reference r_k
is sampled and shaped to s_k; the controller answers u_k = C(s_k, y_k); only then does the
plant integrate to X_{k+1} with u_k held (zero-order hold).

``simulate_batch`` runs N scenarios in one vectorised loop (for sweeps): they must share
the control period and the kind of controller, and may differ in everything else.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from shaped_control.core.controllers import (
    DerivativeOn,
    PIDGains,
    Switching,
    make_controller,
    pid_law_gains,
    smc_law_gains,
)
from shaped_control.core.discrete import discretize, shape_signal
from shaped_control.core.errors import ConfigError
from shaped_control.core.metrics import RunSignals
from shaped_control.core.plant import SensorBatch, TwoMassPlant, actuate
from shaped_control.core.scenario import (
    MAX_SETTLE_S,
    Scenario,
    is_settled,
    run_complete,
    steps_for,
)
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


def simulate(
    scenario: Scenario, n_steps: int | None = None, *, compiled: bool | None = None
) -> SimResult:
    """Run one scenario offline; ``n_steps`` fixes the length (default: the end rule)."""
    return simulate_batch([scenario], n_steps, compiled=compiled)[0]


#: Steps run between two looks at the end rule (and per draw of the sensors' normals).
CHUNK_STEPS = 1024


def compiled_available() -> bool:
    """Whether the compiled loop (numba) can be used here."""
    return importlib.util.find_spec("numba") is not None


def simulate_batch(
    scenarios: Sequence[Scenario], n_steps: int | None = None, *, compiled: bool | None = None
) -> list[SimResult]:
    """Run several scenarios in one vectorised loop over time; one SimResult each.

    Without ``n_steps`` the batch runs to the end rule of ``run_complete`` for all of them
    (the longest scenario, then until every plant has settled when none fixes a duration).
    ``compiled``: run the compiled loop (``compiled_loop``, numba) or the numpy loop; None
    takes the compiled one when numba is installed. Both give the same numbers.
    """
    if not scenarios:
        raise ConfigError("scenarios is empty: expected at least one scenario")
    first = scenarios[0]
    _require_same(scenarios, "control_period_s", lambda s: s.period_ns)
    _require_same(scenarios, "substeps", lambda s: s.substeps)
    _require_same(scenarios, "the kind of controller", lambda s: type(s.controller))
    dt = first.dt_s
    min_steps = n_steps if n_steps is not None else max(s.n_steps for s in scenarios)
    until_settled = n_steps is None and all(s.until_settled for s in scenarios)
    capacity = min_steps + (steps_for(MAX_SETTLE_S, dt) if until_settled else 0)
    t_s = sample_times_ns(capacity, first.period_ns) / NS_PER_S
    loop = _Loop(scenarios, t_s)
    use_compiled = compiled_available() if compiled is None else compiled
    k = (
        loop.run_compiled(min_steps, until_settled)
        if use_compiled
        else loop.run_numpy(min_steps, until_settled)
    )
    return [
        SimResult(
            t_s=t_s[:k],
            reference=loop.reference[loop.rows[b], :k],
            shaped=loop.shaped[loop.rows[b], :k],
            state=loop.states[b, :k],
            measured=loop.measured[b, :k],
            effort_n=loop.effort[b, :k],
            command_n=loop.command[b, :k],
            saturated=loop.saturated[b, :k],
            umax_n=scenarios[b].umax_n,
        )
        for b in range(len(scenarios))
    ]


class _Loop:
    """One batch's inputs (references, plant, sensors, controller) and its output arrays."""

    def __init__(self, scenarios: Sequence[Scenario], t_s: np.ndarray) -> None:
        first = scenarios[0]
        batch, capacity, dt = len(scenarios), len(t_s), first.dt_s
        self.scenarios = scenarios
        # a sweep shares its references: each distinct one is computed and kept once
        keys = [(s.trajectory, s.shaper) for s in scenarios]
        distinct = list(dict.fromkeys(keys))
        self.rows = np.array([distinct.index(key) for key in keys], dtype=np.int64)  # (B,)
        self.reference = np.stack([trajectory.sample(t_s) for trajectory, _ in distinct])
        self.shaped = np.stack(
            [
                shape_signal(discretize(shaper, dt), reference)
                for (_, shaper), reference in zip(distinct, self.reference, strict=True)
            ]
        )  # (distinct, capacity, 3), the row of element b is rows[b]
        self.plant = TwoMassPlant([s.plant for s in scenarios], dt, first.substeps)
        self.sensors = SensorBatch([s.sensor for s in scenarios])
        self.limit = np.array([s.actuator_limit_n for s in scenarios], dtype=float)
        self.state = np.zeros((batch, 4))
        self.state[:, [0, 2]] = np.array([s.initial_position_m for s in scenarios])[:, None]
        self.states = np.empty((batch, capacity, 4))
        self.measured = np.empty((batch, capacity, 2))
        self.effort = np.empty((batch, capacity))
        self.command = np.empty((batch, capacity))
        self.saturated = np.empty((batch, capacity), dtype=bool)

    @property
    def capacity(self) -> int:
        """Steps the output arrays hold: the most the run can take."""
        return self.states.shape[1]

    def run_numpy(self, min_steps: int, until_settled: bool) -> int:
        """The loop in numpy, one step at a time, with the core's controller; steps done."""
        dt = self.scenarios[0].dt_s
        controller = make_controller([s.controller for s in self.scenarios], dt)
        normals = np.empty((len(self.scenarios), 0, 2))
        k = 0
        while not run_complete(k, min_steps, self.state, until_settled=until_settled, dt_s=dt):
            if k % CHUNK_STEPS == 0:
                normals = self.sensors.normals(min(CHUNK_STEPS, self.capacity - k))
            self.states[:, k] = self.state
            y = self.sensors.measure(self.state, normals[:, k % CHUNK_STEPS])
            self.measured[:, k] = y
            command = controller.step(self.shaped[self.rows, k], y)
            self.command[:, k] = controller.command
            u, clamped = actuate(command, self.limit)
            self.effort[:, k] = u
            self.saturated[:, k] = controller.saturated | clamped
            self.state = self.plant.step(self.state, u)
            k += 1
        return k

    def run_compiled(self, min_steps: int, until_settled: bool) -> int:
        """The loop compiled (``compiled_loop``), a chunk of steps per call; steps done.

        The end rule is looked at after each chunk, on the states the chunk stored: the run
        ends at the first step where ``run_complete`` holds (later steps are dropped).
        """
        steps = self._kernel()
        dt = self.scenarios[0].dt_s
        k = 0
        while not run_complete(k, min_steps, self.state, until_settled=until_settled, dt_s=dt):
            end = min(k + CHUNK_STEPS, self.capacity if until_settled else min_steps)
            steps(k, end, self.sensors.normals(end - k))
            done = self._first_complete(max(k, min_steps), end, until_settled)
            if done is not None:
                return done
            k = end
        return k

    def _first_complete(self, low: int, end: int, until_settled: bool) -> int | None:
        """The first k in [low, end) where every plant has settled (the stored states)."""
        if not until_settled or end <= low:
            return None
        hits = np.flatnonzero(is_settled(self.states[:, low:end]).all(axis=0))
        return low + int(hits[0]) if hits.size else None

    def _kernel(self) -> Callable[[int, int, np.ndarray], None]:
        """The compiled steps of this batch's controller, bound to its arrays."""
        from shaped_control.core import compiled_loop

        pid_steps, smc_steps = compiled_loop.compiled()
        ad, bd = self.plant.substep_matrices
        fixed = (self.sensors.std, self.sensors.step, ad, bd, self.plant.substeps, self.limit)
        out = (self.state, self.states, self.measured, self.effort, self.command, self.saturated)
        configs = [s.controller for s in self.scenarios]
        dt = self.scenarios[0].dt_s
        make_controller(list(dict.fromkeys(configs)), dt)  # refuses what the numpy loop refuses
        if isinstance(configs[0], PIDGains):
            gains = np.array([pid_law_gains(c) for c in configs]).T.copy()
            on_error = configs[0].derivative_on is DerivativeOn.ERROR
            integral, derivative = np.zeros(len(configs)), np.zeros(len(configs))
            started = np.zeros(1, dtype=np.bool_)

            def pid(k0: int, k1: int, normals: np.ndarray) -> None:
                pid_steps(
                    k0, k1, self.shaped, self.rows, normals, *fixed,
                    gains, on_error, dt, integral, derivative, started, *out,
                )  # fmt: skip

            return pid
        gains = np.array([smc_law_gains(c) for c in configs]).T.copy()
        umax = np.array([c.umax_n for c in configs], dtype=float)
        saturating = configs[0].switching is Switching.SAT

        def smc(k0: int, k1: int, normals: np.ndarray) -> None:
            smc_steps(
                k0, k1, self.shaped, self.rows, normals, *fixed, gains, umax, saturating, *out
            )

        return smc


def _require_same(
    scenarios: Sequence[Scenario], what: str, key: Callable[[Scenario], object]
) -> None:
    if any(key(s) != key(scenarios[0]) for s in scenarios):
        raise ConfigError(f"scenarios differ in {what}: a batch needs one")
