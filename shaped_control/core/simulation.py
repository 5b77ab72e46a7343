"""Offline closed-loop simulation: trajectory -> shaper -> controller -> plant.

It follows the lockstep semantics of the node graph exactly. At step k, t_k = k * dt
(integer nanoseconds): the plant's state X_k gives the measurement y_k; the reference r_k
is sampled and shaped to s_k; the controller answers u_k = C(s_k, y_k); only then does the
plant integrate to X_{k+1} with u_k held (zero-order hold).

``simulate_batch`` runs N scenarios in one vectorised loop (for sweeps): they must share
the control period and the kind of controller, and may differ in everything else. Compiled
(numba), the loop runs over the batch on every core. It keeps every sample of every run;
``simulate_metrics`` runs the same laws but keeps each run's metrics only, folded inside
the compiled loop at each step (the numpy fallback: chunk by chunk), so that a sweep's
memory does not grow with its runs' steps and a first call does not pay for touching a
trace it never reads.
"""

from __future__ import annotations

import contextlib
import functools
import gc
import importlib.util
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from shaped_control.core import compiled_loop, metrics
from shaped_control.core.controllers import (
    DerivativeOn,
    PIDGains,
    Switching,
    make_controller,
    pid_law_gains,
    smc_law_gains,
)
from shaped_control.core.discrete import discretize, shape_signal
from shaped_control.core.errors import ConfigError, require_non_negative
from shaped_control.core.metrics import (
    DEFAULT_SETTLE_S,
    WINDOW_SLACK_S,
    Metrics,
    RunSignals,
    WaitPhase,
    reduced_metrics,
    shared_window,
    wait_phase,
)
from shaped_control.core.plant import SensorBatch, TwoMassPlant, actuate
from shaped_control.core.scenario import (
    MAX_SETTLE_S,
    SETTLED_TOLERANCE,
    Scenario,
    is_settled,
    period_ns,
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
#: The least batch the compiled loop spreads over numba's threads: below it, waking and
#: joining the threads costs more than they give (on a loaded machine, a time slice each).
PARALLEL_MIN_BATCH = 32
#: Plant steps a chunk of ``simulate_metrics`` holds: the numpy fallback's buffers (about
#: 72 bytes a step), the compiled loop's noisy sensors' draws (16 bytes a step; quiet ones
#: draw nothing, and their batch runs in one call). They do not grow with the run.
REDUCED_CHUNK = 1 << 20
#: The most steps a chunk of ``simulate_metrics`` spans (at least 16).
REDUCED_CHUNK_STEPS = 8192


def compiled_available() -> bool:
    """Whether the compiled loop (numba) can be used here."""
    return importlib.util.find_spec("numba") is not None


@dataclass(frozen=True)
class _Plan:
    """How long a batch runs: at least ``min_steps``, to ``capacity`` if until settled."""

    min_steps: int
    until_settled: bool
    capacity: int
    t_s: np.ndarray  # (capacity,)


def _plan(scenarios: Sequence[Scenario], n_steps: int | None) -> _Plan:
    if not scenarios:
        raise ConfigError("scenarios is empty: expected at least one scenario")
    first = scenarios[0]
    periods = (period_ns(dt_s) for dt_s in dict.fromkeys(s.dt_s for s in scenarios))
    _require_same("control_period_s", periods)
    _require_same("substeps", (s.substeps for s in scenarios))
    _require_same("the kind of controller", (type(s.controller) for s in scenarios))
    min_steps = n_steps if n_steps is not None else max(s.n_steps for s in scenarios)
    until_settled = n_steps is None and all(s.until_settled for s in scenarios)
    capacity = min_steps + (steps_for(MAX_SETTLE_S, first.dt_s) if until_settled else 0)
    t_s = sample_times_ns(capacity, first.period_ns) / NS_PER_S
    return _Plan(min_steps, until_settled, capacity, t_s)


def simulate_batch(
    scenarios: Sequence[Scenario], n_steps: int | None = None, *, compiled: bool | None = None
) -> list[SimResult]:
    """Run several scenarios in one vectorised loop over time; one SimResult each.

    Without ``n_steps`` the batch runs to the end rule of ``run_complete`` for all of them
    (the longest scenario, then until every plant has settled when none fixes a duration).
    ``compiled``: run the compiled loop (``compiled_loop``, numba, over both cores) or the
    numpy loop; None takes the compiled one when numba is installed. Both give the same
    numbers. Every sample of every run is kept: see ``simulate_metrics`` for sweeps.
    """
    plan = _plan(scenarios, n_steps)
    loop = _Loop(scenarios, plan, plan.capacity)
    k = loop.run(_use_compiled(compiled), CHUNK_STEPS, len(scenarios) >= PARALLEL_MIN_BATCH)
    return [
        SimResult(
            t_s=plan.t_s[:k],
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


def simulate_metrics(
    scenarios: Sequence[Scenario],
    n_steps: int | None = None,
    *,
    settle_s: float = DEFAULT_SETTLE_S,
    residual_s: Sequence[tuple[float, float] | None] | None = None,
    compiled: bool | None = None,
) -> list[Metrics]:
    """The metrics of each scenario's run, reduced as the batch runs: no trace is kept.

    Each is ``compute_metrics`` of the scenario's run alone (``simulate(scenario,
    n_steps)``: its own end rule, its own residual window), the maxima, counts and windows
    bit for bit, the root mean squares to a few ulps (summed in step order, not pairwise).
    Compiled, each run's metrics are folded in the loop as it steps (no trace, no buffer
    per step), the batch spread over numba's threads; each run steps alone (its own PID
    filter start, its own end), so its numbers do not depend on its batch or the threads.
    The plants are discretised, and the final metrics computed, for the batch at once.
    ``residual_s``: for each scenario, a residual window (s) to measure it in instead of its
    own, e.g. ``shared_residual_window`` of it and another (its residual metrics are then
    those ``compare_metrics`` gives it beside the other's run; the rest stays its own).
    """
    plan = _plan(scenarios, n_steps)  # refuses what simulate_batch refuses
    require_non_negative("settle_s", settle_s, "the residual window")
    given = list(residual_s) if residual_s is not None else [None] * len(scenarios)
    if len(given) != len(scenarios):
        raise ConfigError(f"residual_s has {len(given)} windows for {len(scenarios)} scenarios")
    with _collector_paused():
        return _reduced(scenarios, plan, n_steps, settle_s, given, compiled=_use_compiled(compiled))


#: The calls of ``_collector_paused`` under way (any thread), and whether the collector
#: was on when the first of them began; the lock guards both.
_PAUSED = {"calls": 0, "was_on": False}
_PAUSED_LOCK = threading.Lock()


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off for the block, as it was after the last one.

    A batch allocates tens of thousands of small objects that hold no cycle (its keys, its
    runs' Metrics); each collection they trigger walks every object the caller holds (a
    sweep's scenarios) for nothing: a few microseconds a run. Counted, so that concurrent
    calls (threads) leave the collector as the first found it.
    """
    with _PAUSED_LOCK:
        if _PAUSED["calls"] == 0:
            _PAUSED["was_on"] = gc.isenabled()
            gc.disable()
        _PAUSED["calls"] += 1
    try:
        yield
    finally:
        with _PAUSED_LOCK:
            _PAUSED["calls"] -= 1
            if _PAUSED["calls"] == 0 and _PAUSED["was_on"]:
                gc.enable()


def _reduced(
    scenarios: Sequence[Scenario],
    batch: _Plan,
    n_steps: int | None,
    settle_s: float,
    given: list[tuple[float, float] | None],
    *,
    compiled: bool,
) -> list[Metrics]:
    """``simulate_metrics`` of a batch (``batch``: its plan), reduced in the compiled loop.

    Without numba: the numpy loop, its chunks folded by ``reduce_steps``.
    """
    low, until, ends = _own_ends(scenarios, n_steps)
    capacity = int(ends.max())
    t_s = sample_times_ns(capacity, scenarios[0].period_ns) / NS_PER_S
    plan = _Plan(batch.min_steps, False, capacity, t_s)
    if compiled:
        loop = _Loop(scenarios, plan, 0)  # no trace: the kernel reduces as it steps
        reduction = _Reduction(loop, (low, until, ends), settle_s, given)
        loop.run_compiled_reduced(reduction, len(scenarios) >= PARALLEL_MIN_BATCH)
    else:
        chunk = max(16, min(REDUCED_CHUNK_STEPS, REDUCED_CHUNK // len(scenarios)))
        loop = _Loop(scenarios, plan, chunk)
        reduction = _Reduction(loop, (low, until, ends), settle_s, given)
        loop.run_reduced(chunk, reduction)
    return reduction.metrics()


def _own_ends(
    scenarios: Sequence[Scenario], n_steps: int | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each run's least steps, whether it then runs until settled, and its last step.

    As ``simulate(scenario, n_steps)`` alone: ``n_steps``, else the scenario's steps, then
    (when no duration is fixed) until it has settled or timed out.
    """
    fixed = n_steps is not None
    low = np.array([n_steps if fixed else s.n_steps for s in scenarios], dtype=np.int64)
    until = np.array([not fixed and s.until_settled for s in scenarios])
    timeout = steps_for(MAX_SETTLE_S, scenarios[0].dt_s)
    return low, until, np.where(until, low + timeout, low)


def _use_compiled(compiled: bool | None) -> bool:
    return compiled_available() if compiled is None else compiled


class _Loop:
    """One batch's inputs (references, plant, sensors, controller) and its output arrays.

    The outputs hold ``length`` steps: the whole run, or a chunk at a time (step k is
    stored at ``k - base``).
    """

    def __init__(self, scenarios: Sequence[Scenario], plan: _Plan, length: int) -> None:
        first = scenarios[0]
        batch, dt = len(scenarios), first.dt_s
        self.scenarios, self.plan, self.base = scenarios, plan, 0
        # a sweep shares its references: each distinct one is computed and kept once
        keys = [(s.trajectory, s.shaper, s.placement) for s in scenarios]
        index = {key: row for row, key in enumerate(dict.fromkeys(keys))}
        distinct = list(index)
        self.rows = np.array([index[key] for key in keys], dtype=np.int64)  # (B,)
        self.reference = np.stack([trajectory.sample(plan.t_s) for trajectory, _, _ in distinct])
        self.shaped = np.stack(
            [
                shape_signal(discretize(shaper, dt, placement), reference)
                for (_, shaper, placement), reference in zip(distinct, self.reference, strict=True)
            ]
        )  # (distinct, capacity, 3), the row of element b is rows[b]
        self.plant = TwoMassPlant([s.plant for s in scenarios], dt, first.substeps)
        self.sensors = SensorBatch([s.sensor for s in scenarios])
        self.limit = np.array([s.actuator_limit_n for s in scenarios], dtype=float)
        self.state = np.zeros((batch, 4))
        self.state[:, [0, 2]] = np.array([s.initial_position_m for s in scenarios])[:, None]
        self.states = np.empty((batch, length, 4))
        self.measured = np.empty((batch, length, 2))
        self.effort = np.empty((batch, length))
        self.command = np.empty((batch, length))
        self.saturated = np.empty((batch, length), dtype=bool)

    def run(self, compiled: bool, chunk: int, parallel: bool) -> int:
        """Run to the end rule, ``chunk`` steps between two looks at it; steps done.

        The end rule is looked at after each chunk, on the states the chunk stored: the run
        ends at the first step where ``run_complete`` holds (later steps are dropped).
        ``parallel``: the compiled loop over numba's threads, else on this one.
        """
        steps = self._kernel(parallel) if compiled else self._numpy_steps()
        plan, dt = self.plan, self.scenarios[0].dt_s
        k = 0
        complete = functools.partial(run_complete, until_settled=plan.until_settled, dt_s=dt)
        while not complete(k, plan.min_steps, self.state):
            end = min(k + chunk, plan.capacity)
            steps(k, end, self.sensors.normals(end - k))
            done = self._first_complete(max(k, plan.min_steps), end)
            if done is not None:
                return done
            k = end
        return k

    def run_reduced(self, chunk: int, reduction: _Reduction) -> None:
        """The numpy loop until every run has ended, each chunk stored from ``base``, folded."""
        steps = self._numpy_steps()
        k = 0
        while k < reduction.last():
            end = min(k + chunk, self.plan.capacity)
            self.base = k
            steps(k, end, self.sensors.normals(end - k))
            reduction.fold(k, end)
            k = end

    def run_compiled_reduced(self, reduction: _Reduction, parallel: bool) -> None:
        """The compiled loop, each run reduced in it as it steps, until every run has ended.

        Quiet sensors draw nothing: the whole run is one call; noisy ones draw their
        normals a chunk at a time (at most REDUCED_CHUNK of them held).
        """
        pid, smc = compiled_loop.compiled(parallel, reduced=True)
        is_pid, law = self._law()
        batch, noisy = len(self.scenarios), self.sensors.noisy
        if is_pid:  # each run's own integral, derivative and filter start
            law = (*law, np.zeros(batch), np.zeros(batch), np.zeros(batch, dtype=np.bool_))
        ad, bd = self.plant.substep_matrices
        fixed = (self.sensors.std, self.sensors.step, ad, bd, self.plant.substeps, self.limit)
        tail = (self.state, SETTLED_TOLERANCE, *reduction.kernel_inputs)
        drawing = int(np.count_nonzero(noisy >= 0))
        chunk = max(16, min(REDUCED_CHUNK_STEPS, REDUCED_CHUNK // drawing)) if drawing else None
        k = 0
        while k < reduction.last():
            end = self.plan.capacity if chunk is None else min(k + chunk, self.plan.capacity)
            normals = self.sensors.noisy_normals(end - k)
            (pid if is_pid else smc)(
                k, end, self.shaped, self.reference, self.rows, normals, noisy, *fixed, *law,
                *tail,
            )  # fmt: skip
            k = end

    def _first_complete(self, low: int, end: int) -> int | None:
        """The first k in [low, end) where every plant has settled (the stored states)."""
        if not self.plan.until_settled or end <= low:
            return None
        settled = is_settled(self.states[:, low - self.base : end - self.base])
        hits = np.flatnonzero(settled.all(axis=0))
        return low + int(hits[0]) if hits.size else None

    def _numpy_steps(self) -> Callable[[int, int, np.ndarray], None]:
        """The loop in numpy, one step at a time, with the core's controller."""
        controller = make_controller([s.controller for s in self.scenarios], self.scenarios[0].dt_s)

        def steps(k0: int, k1: int, normals: np.ndarray) -> None:
            for k in range(k0, k1):
                i = k - self.base
                self.states[:, i] = self.state
                y = self.sensors.measure(self.state, normals[:, k - k0])
                self.measured[:, i] = y
                command = controller.step(self.shaped[self.rows, k], y)
                self.command[:, i] = controller.command
                u, clamped = actuate(command, self.limit)
                self.effort[:, i] = u
                self.saturated[:, i] = controller.saturated | clamped
                self.state = self.plant.step(self.state, u)

        return steps

    def _law(self) -> tuple[bool, tuple[object, ...]]:
        """Whether the batch's law is PID, and its compiled loop's arguments for the law."""
        configs = [s.controller for s in self.scenarios]
        index = {config: row for row, config in enumerate(dict.fromkeys(configs))}
        distinct, rows = list(index), [index[config] for config in configs]
        dt = self.scenarios[0].dt_s
        make_controller(distinct, dt)  # refuses what the numpy loop refuses
        first = distinct[0]
        if isinstance(first, PIDGains):
            gains = np.array([pid_law_gains(c) for c in distinct])[rows].T.copy()
            return True, (gains, first.derivative_on is DerivativeOn.ERROR, dt)
        gains = np.array([smc_law_gains(c) for c in distinct])[rows].T.copy()
        umax = np.array([c.umax_n for c in distinct], dtype=float)[rows]
        return False, (gains, umax, first.switching is Switching.SAT)

    def _kernel(self, parallel: bool = True) -> Callable[[int, int, np.ndarray], None]:
        """The compiled steps of this batch's controller, bound to its arrays.

        ``parallel``: over the batch on numba's threads, else on this thread without the GIL.
        """
        pid_steps, smc_steps = compiled_loop.compiled(parallel)
        ad, bd = self.plant.substep_matrices
        fixed = (self.sensors.std, self.sensors.step, ad, bd, self.plant.substeps, self.limit)
        out = (self.state, self.states, self.measured, self.effort, self.command, self.saturated)
        is_pid, law = self._law()
        if is_pid:
            batch = len(self.scenarios)
            state = (np.zeros(batch), np.zeros(batch), np.zeros(1, dtype=np.bool_))

            def pid(k0: int, k1: int, normals: np.ndarray) -> None:
                pid_steps(
                    k0, k1, self.base, self.shaped, self.rows, normals, *fixed, *law, *state,
                    *out,
                )  # fmt: skip

            return pid

        def smc(k0: int, k1: int, normals: np.ndarray) -> None:
            smc_steps(k0, k1, self.base, self.shaped, self.rows, normals, *fixed, *law, *out)

        return smc


class _Reduction:
    """Each run's own end and residual window, and its running reduction of the metrics."""

    def __init__(
        self,
        loop: _Loop,
        ends: tuple[np.ndarray, np.ndarray, np.ndarray],
        settle_s: float,
        given: list[tuple[float, float] | None],
    ) -> None:
        self.loop = loop
        # each run ends at ``low``, or (``until``) at its first settled step from there
        self.low, self.until, self.ends = ends
        self.raw = np.ascontiguousarray(loop.reference[:, :, 0])
        self.shaped = np.ascontiguousarray(loop.shaped[:, :, 0])
        self.umax = np.array([s.umax_n for s in loop.scenarios], dtype=float)
        keys = list(zip(loop.rows.tolist(), self.low.tolist(), given, strict=True))
        index = {key: row for row, key in enumerate(dict.fromkeys(keys))}
        #: each run's row of ``windows``: one per distinct reference, length and window
        self.which = np.array([index[key] for key in keys], dtype=np.int64)
        self.windows = [self._window(*key, settle_s) for key in index]
        steps = np.array([steps for _, _, steps in self.windows], dtype=np.int64)
        self.residual = steps.reshape(-1, 2)[self.which]
        self.target = np.array([phase.target for phase, _, _ in self.windows])[self.which]
        self.reduced = metrics.new_reduction(len(loop.scenarios))
        #: what the compiled loop reduces with: each run's least steps, whether it then
        #: runs until settled, its window's steps; its target and limit; its end; its row
        self.kernel_inputs = (
            np.column_stack((self.low, self.until, self.residual)).astype(np.int64),
            np.column_stack((self.target, self.umax)),
            self.ends,
            self.reduced,
        )

    def last(self) -> int:
        """The steps the batch must run: to the last run's end as known so far."""
        return int(self.ends.max())

    def _window(
        self, row: int, steps: int, given: tuple[float, float] | None, settle_s: float
    ) -> tuple[WaitPhase, tuple[float, float], tuple[int, int]]:
        """The wait phase, residual window (s, own unless given) and its steps of ``row``."""
        t, raw, shaped = self.loop.plan.t_s[:steps], self.raw[row, :steps], self.shaped[row, :steps]
        own = shared_window([_stand_in(t, raw, shaped)], settle_s).residual_s
        opens, closes = own if given is None else given
        low = int(np.searchsorted(t, opens - WINDOW_SLACK_S, side="left"))
        high = int(np.searchsorted(t, closes + WINDOW_SLACK_S, side="right"))
        return wait_phase(t, raw, shaped), (opens, closes), (low, high)

    def fold(self, k: int, end: int) -> None:
        """Find the runs that settle in steps k..end-1, then fold those steps into each."""
        loop = self.loop
        open_rows = np.flatnonzero(self.until & (self.ends > k) & (self.low < end))
        if open_rows.size:
            first = max(k, int(self.low[open_rows].min()))
            steps = np.arange(first, end)
            ending = (
                is_settled(loop.states[open_rows, first - loop.base : end - loop.base])
                & (steps >= self.low[open_rows, None])
                & (steps < self.ends[open_rows, None])
            )
            hit = ending.any(axis=1)
            self.ends[open_rows[hit]] = first + np.argmax(ending[hit], axis=1)
        metrics.reduce_steps(
            k, end, loop.base, self.ends, loop.rows, loop.states, loop.effort, loop.command,
            self.raw, self.shaped, self.umax, self.residual, self.target, self.reduced,
        )  # fmt: skip

    def metrics(self) -> list[Metrics]:
        """Each run's metrics from its reduction."""
        which = self.which.tolist()
        delays = [phase.finished_s - phase.arrived_s for phase, _, _ in self.windows]
        windows = [residual_s for _, residual_s, _ in self.windows]
        return reduced_metrics(
            self.reduced, [delays[row] for row in which], [windows[row] for row in which],
            self.loop.plan.t_s, self.ends,
        )  # fmt: skip


def _stand_in(t_s: np.ndarray, raw: np.ndarray, shaped: np.ndarray) -> RunSignals:
    """Signals for finding a window: the reference positions decide it, and stand in."""
    return RunSignals(t_s, raw, shaped, raw, raw, raw, 1.0)


def shared_residual_window(
    scenarios: Sequence[Scenario],
    n_steps: int | None = None,
    settle_s: float = DEFAULT_SETTLE_S,
) -> tuple[float, float]:
    """The residual window (s) ``compare_metrics`` gives these scenarios' runs, each alone.

    Found in their references alone (``shared_window``), sampled over each one's steps.
    """
    signals = []
    for scenario in scenarios:
        steps = n_steps if n_steps is not None else scenario.n_steps
        t_s = sample_times_ns(steps, scenario.period_ns) / NS_PER_S
        reference = scenario.trajectory.sample(t_s)
        shaped = shape_signal(
            discretize(scenario.shaper, scenario.dt_s, scenario.placement), reference
        )
        signals.append(_stand_in(t_s, reference[:, 0], shaped[:, 0]))
    return shared_window(signals, settle_s).residual_s


def _require_same(what: str, values: Iterable[object]) -> None:
    """Refuse a batch whose scenarios differ in ``what`` (``values``: each one's)."""
    if len(set(values)) > 1:
        raise ConfigError(f"scenarios differ in {what}: a batch needs one")
