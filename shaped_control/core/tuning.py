"""Optimal PID gains, the paper's eq. 7: least squared tracking error within the force limit.

The problem: minimise J = integral of (x1 - xd)^2 dt over the reference, subject to
max |F| <= umax, on a linear simulation of the plant (the paper used fmincon on the
reduced-order model of eq. 6, mass 1 alone). Here the plant is simulated exactly (zero-order
hold at the control period) with the graph's own discrete PID (``PIDController``), and J is
the sum over the discrete samples t_k = k dt of the whole reference (the shaped one's end
included): J = dt * sum_k (x1(t_k) - xd(t_k))^2, with x1(t_k) the state before u_k acts.
The constraint is on the controller's command before any clamp: the candidates run with an
unbounded actuator, so a feasible candidate is exactly what the graph runs (its clamp and
anti-windup never act).

The search is global, then local: a quasi-random (Sobol) sample of the box of gains in log
space, evaluated in one vectorised batch, gives the starting points (the baseline gains
among them); SLSQP refines each, its gradients by central differences evaluated as one
batch as well. The best feasible end point wins.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.optimize

from shaped_control.core.controllers import PIDController, PIDGains
from shaped_control.core.discrete import discretize, shape_signal
from shaped_control.core.errors import ConfigError, ShapedControlError, require_non_negative
from shaped_control.core.metrics import Metrics, compare_metrics
from shaped_control.core.plant import SensorModel, TwoMassParams, zoh
from shaped_control.core.scenario import Scenario, steps_for
from shaped_control.core.simulation import sample_times_ns, simulate_batch
from shaped_control.wire import NS_PER_S

#: The box searched, per gain (kp N/m, ki N/(m s), kd N s/m): searched in log10 space.
GAIN_BOUNDS = ((1.0, 1e5), (1e-2, 1e5), (1e-1, 1e4))
#: Relative step of the central differences, in log10 of the gains.
_STEP = 1e-4
#: The constraint keeps this relative margin below umax, so that SLSQP's tolerance cannot
#: leave the optimum a hair above the limit (75 N: 75 uN).
_MARGIN = 1e-6
#: A local search stops when J changes by less than this fraction over 3 iterations.
STALL = 1e-5
#: The limit counts as active when the peak force is within this fraction of umax.
ACTIVE_FRACTION = 1e-3


class TuningModel(enum.Enum):
    """The plant the gains are tuned on."""

    REDUCED = "reduced"  # mass 1 alone, eq. 6: m1 x1'' = u - k1 x1 - b1 x1' (the paper's)
    FULL = "full"  # the two-mass plant of eqs. 4-5


def reduced_order_matrices(params: TwoMassParams) -> tuple[np.ndarray, np.ndarray]:
    """Continuous A (2x2) and B (2,) of eq. 6, states [x1, v1]: the hidden mode removed."""
    m1, k1, b1 = params.m1_kg, params.k1_n_m, params.b1_n_s_m
    return np.array([[0.0, 1.0], [-k1 / m1, -b1 / m1]]), np.array([0.0, 1.0 / m1])


@dataclass(frozen=True)
class Evaluation:
    """Cost J (m^2 s) and peak |command| (N) of each candidate; traces (n, B) on request."""

    cost: np.ndarray
    peak_n: np.ndarray
    x1: np.ndarray | None = None
    command_n: np.ndarray | None = None


class TuningProblem:
    """Eq. 7 for one scenario: its reference, its plant (reduced or full), its PID options.

    The reference is the scenario's shaped reference (its shaper ``none`` for the unshaped
    one) over the whole shaped trajectory; the PID's options (derivative, filter, integral
    limit) are the scenario's, only kp, ki and kd vary. The sensor is ideal.
    """

    def __init__(self, scenario: Scenario, model: TuningModel = TuningModel.REDUCED) -> None:
        if not isinstance(scenario.controller, PIDGains):
            raise ConfigError("the scenario's controller.type is not pid: tune-pid tunes a PID")
        self.scenario = scenario
        self.model = model
        self.dt_s = scenario.dt_s
        self.umax_n = scenario.umax_n
        self.template = scenario.controller
        n = steps_for(scenario.planned_end_s, self.dt_s)
        self.t_s = sample_times_ns(n, scenario.period_ns) / NS_PER_S
        raw = scenario.trajectory.sample(self.t_s)
        self.reference = shape_signal(
            discretize(scenario.shaper, self.dt_s, scenario.placement), raw
        )
        if model is TuningModel.REDUCED:
            a, b = reduced_order_matrices(scenario.plant)
        else:
            a, b = scenario.plant.state_matrices()
        self._ad, self._bd = zoh(a, b, self.dt_s)
        self._start = np.zeros(len(b))
        self._start[::2] = scenario.initial_position_m  # positions at rest: x1 (and x2)
        self.evaluations = 0  # candidates simulated so far
        self.batches = 0  # vectorised runs so far

    def gains(self, kp: float, ki: float, kd: float) -> PIDGains:
        """The scenario's PID with these gains (and its own actuator limit)."""
        return replace(self.template, kp=float(kp), ki=float(ki), kd=float(kd))

    def evaluate(self, gains: np.ndarray, record: bool = False) -> Evaluation:
        """J and the peak command of each row (kp, ki, kd) of ``gains``, in one batch.

        A candidate whose loop is unstable gets a cost of inf (or a very large one: the
        controller's guard zeroes the effort of a state beyond its signal limit).
        """
        rows = np.atleast_2d(np.asarray(gains, dtype=float))
        batch = len(rows)
        unbounded = [
            replace(self.template, kp=kp, ki=ki, kd=kd, umax_n=np.finfo(float).max)
            for kp, ki, kd in rows
        ]
        controller = PIDController(unbounded, self.dt_s)
        n = len(self.t_s)
        state = np.tile(self._start, (batch, 1))
        cost, peak = np.zeros(batch), np.zeros(batch)
        x1 = np.empty((n, batch)) if record else None
        command = np.empty((n, batch)) if record else None
        reference = np.broadcast_to(self.reference[:, None, :], (n, batch, 3))
        with np.errstate(all="ignore"):
            for k in range(n):
                error = state[:, 0] - self.reference[k, 0]
                cost += error * error
                u = controller.step(reference[k], state[:, :2])
                np.maximum(peak, np.abs(u), out=peak)
                if record:
                    x1[k], command[k] = state[:, 0], u
                state = state @ self._ad.T + u[:, None] * self._bd
            cost = np.where(np.isfinite(cost), cost * self.dt_s, np.inf)
        self.evaluations += batch
        self.batches += 1
        return Evaluation(cost, np.where(np.isfinite(peak), peak, np.inf), x1, command)


@dataclass(frozen=True)
class Start:
    """One local search: where it started and ended, and its cost at each iteration."""

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    cost: float
    peak_n: float
    iterations: int
    message: str
    history: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class TuningResult:
    """The optimum and how it was found; costs in m^2 s, forces in N, gains (kp, ki, kd)."""

    gains: tuple[float, float, float]
    cost: float
    peak_n: float
    umax_n: float
    baseline: tuple[float, float, float]
    baseline_cost: float
    baseline_peak_n: float
    starts: list[Start]
    samples: np.ndarray  # (N, 3) the global stage's gains
    sample_cost: np.ndarray  # (N,)
    sample_peak_n: np.ndarray  # (N,)
    evaluations: int
    batches: int

    @property
    def limit_active(self) -> bool:
        """Whether the optimum uses the force limit (peak within ACTIVE_FRACTION of umax)."""
        return self.peak_n >= self.umax_n * (1.0 - ACTIVE_FRACTION)


def _to_log(gains: Sequence[float]) -> np.ndarray:
    low = np.array([b[0] for b in GAIN_BOUNDS])
    high = np.array([b[1] for b in GAIN_BOUNDS])
    return np.log10(np.clip(np.asarray(gains, dtype=float), low, high))


class _LocalSearch:
    """SLSQP's objective log(J), constraint 1 - peak/umax, and their gradients, from one batch.

    Each new point costs one batch: the point and its 6 central-difference neighbours.
    """

    def __init__(self, problem: TuningProblem) -> None:
        self.problem = problem
        self._seen: dict[tuple[float, ...], tuple[float, np.ndarray, float, np.ndarray]] = {}
        self.history: list[float] = []
        self.best: tuple[float, np.ndarray] | None = None  # (J, z) of the best feasible point

    def _at(self, z: np.ndarray) -> tuple[float, np.ndarray, float, np.ndarray]:
        key = tuple(z)
        if key not in self._seen:
            if len(self._seen) >= 16:  # SLSQP asks again for recent points only
                self._seen.clear()
            steps = _STEP * np.eye(3)
            points = np.vstack([z, z + steps, z - steps])
            done = self.problem.evaluate(10.0**points)
            f = np.log(np.clip(done.cost, 1e-300, 1e300))
            g = 1.0 - _MARGIN - np.minimum(done.peak_n, 1e300) / self.problem.umax_n
            f_slope, g_slope = (f[1:4] - f[4:7]) / (2 * _STEP), (g[1:4] - g[4:7]) / (2 * _STEP)
            self._seen[key] = (float(f[0]), f_slope, float(g[0]), g_slope)
            feasible = g[0] >= -_MARGIN  # peak <= umax
            if feasible and (self.best is None or done.cost[0] < self.best[0]):
                self.best = (float(done.cost[0]), np.array(z))
        return self._seen[key]

    def run(self, start: Sequence[float], max_iterations: int) -> tuple[np.ndarray, int, str]:
        """SLSQP from ``start`` (kp, ki, kd) within GAIN_BOUNDS, in log10 space.

        Returns the best feasible point it evaluated (log10 gains; its end point if none
        was feasible), the iterations and why it stopped. It stops early when J has changed
        by less than STALL of itself over the last 3 iterations at a feasible point: on the
        constraint the flat directions make SLSQP creep for tens of iterations at the 1e-6
        level.
        """
        bounds = [(np.log10(low), np.log10(high)) for low, high in GAIN_BOUNDS]
        z0 = _to_log(start)
        self.best = None
        self.history = [float(np.exp(self._at(z0)[0]))]

        def step(z: np.ndarray) -> None:
            value, _, feasible, _ = self._at(z)
            self.history.append(float(np.exp(value)))
            recent = self.history[-4:]
            stalled = len(recent) == 4 and max(recent) - min(recent) <= STALL * recent[-1]
            if stalled and feasible >= -_MARGIN:  # feasible: peak <= umax
                raise StopIteration

        outcome = scipy.optimize.minimize(
            lambda z: self._at(z)[0],
            z0,
            jac=lambda z: self._at(z)[1],
            method="SLSQP",
            bounds=bounds,
            constraints=[
                {"type": "ineq", "fun": lambda z: self._at(z)[2], "jac": lambda z: self._at(z)[3]}
            ],
            callback=step,
            options={"maxiter": max_iterations, "ftol": 1e-10},
        )
        iterations = len(self.history) - 1
        message = str(outcome.message)
        if "StopIteration" in message:
            message = f"J changed by less than {100 * STALL:g} % over 3 iterations"
        end = self.best[1] if self.best is not None else np.asarray(outcome.x)
        return end, iterations, message


def _starting_points(
    samples: np.ndarray, done: Evaluation, umax_n: float, count: int
) -> list[np.ndarray]:
    """The ``count`` best feasible samples, each at least half a decade from the others."""
    feasible = np.flatnonzero((done.peak_n <= umax_n) & np.isfinite(done.cost))
    chosen: list[np.ndarray] = []
    if count < 1:
        return chosen
    for index in feasible[np.argsort(done.cost[feasible])]:
        z = _to_log(samples[index])
        if all(np.linalg.norm(z - _to_log(other)) >= 0.5 for other in chosen):
            chosen.append(samples[index])
        if len(chosen) == count:
            break
    return chosen


def _best_sample(samples: np.ndarray, done: Evaluation, umax_n: float) -> list[Start]:
    """The cheapest sample of the global stage within the limit, as a search of no step."""
    chosen = _starting_points(samples, done, umax_n, 1)
    if not chosen:
        return []
    index = int(np.flatnonzero(np.all(samples == chosen[0], axis=1))[0])
    gains = tuple(float(g) for g in chosen[0])
    message = "the best sample within the limit: every local search ended beyond it"
    return [Start(gains, gains, float(done.cost[index]), float(done.peak_n[index]), 0, message)]


def tune_pid(
    problem: TuningProblem,
    baseline: Sequence[float],
    *,
    starts: int = 4,
    samples: int = 256,
    seed: int = 0,
    max_iterations: int = 60,
    progress: Callable[[str], None] | None = None,
) -> TuningResult:
    """Solve eq. 7 for ``problem``: the global sample, then SLSQP from ``starts`` points.

    The starting points are ``baseline`` (kp, ki, kd: the gains to compare with, the paper's
    by default) and the best ``starts - 1`` distinct feasible samples. Raises
    ShapedControlError if no candidate keeps the peak force within umax.
    """
    say = progress or (lambda _text: None)
    for name, value in (
        ("starts", starts),
        ("samples", samples),
        ("max_iterations", max_iterations),
    ):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"{name}={value!r} is out of range: expected an integer >= 1")
    base = tuple(
        require_non_negative(name, value, "the baseline gains")
        for name, value in zip(("kp", "ki", "kd"), baseline, strict=True)
    )
    grid = _sobol_grid(samples, seed)
    say(f"global stage: {samples} candidate gains in one batch of {len(problem.t_s)} steps")
    everything = problem.evaluate(np.vstack([base, grid]))
    global_stage = Evaluation(everything.cost[1:], everything.peak_n[1:])
    points = [np.array(base), *_starting_points(grid, global_stage, problem.umax_n, starts - 1)]
    found = _checked_ends(problem, _local_searches(problem, points, max_iterations, say))
    feasible = [s for s in found if s.peak_n <= problem.umax_n and np.isfinite(s.cost)]
    if not feasible:  # every local search ended beyond the limit: the best sample within it
        feasible = _best_sample(grid, global_stage, problem.umax_n)
    if not feasible:
        raise ShapedControlError(
            f"no PID gains in the search box keep the peak force within umax_n="
            f"{problem.umax_n:g} N on this reference (smallest peak found: "
            f"{float(np.min(everything.peak_n)):.4g} N)"
        )
    best = min(feasible, key=lambda s: s.cost)
    return TuningResult(
        gains=best.end,
        cost=best.cost,
        peak_n=best.peak_n,
        umax_n=problem.umax_n,
        baseline=base,
        baseline_cost=float(everything.cost[0]),
        baseline_peak_n=float(everything.peak_n[0]),
        starts=found,
        samples=grid,
        sample_cost=global_stage.cost,
        sample_peak_n=global_stage.peak_n,
        evaluations=problem.evaluations,
        batches=problem.batches,
    )


def _sobol_grid(samples: int, seed: int) -> np.ndarray:
    """``samples`` gains (samples, 3) spread over GAIN_BOUNDS in log scale (scrambled Sobol)."""
    from scipy.stats import qmc  # noqa: PLC0415 (scipy.stats: seconds; tune-pid --help stays quick)

    low = np.log10([b[0] for b in GAIN_BOUNDS])
    high = np.log10([b[1] for b in GAIN_BOUNDS])
    return 10.0 ** (low + (high - low) * qmc.Sobol(3, seed=seed).random(samples))


def _local_searches(
    problem: TuningProblem,
    points: Sequence[np.ndarray],
    max_iterations: int,
    say: Callable[[str], None],
) -> list[Start]:
    """SLSQP from each of ``points``; each Start's cost and peak are still to be checked."""
    search = _LocalSearch(problem)
    found: list[Start] = []
    for index, point in enumerate(points, start=1):
        z, iterations, message = search.run(point, max_iterations)
        end = tuple(float(g) for g in 10.0**z)
        start = tuple(float(g) for g in point)
        history = list(search.history)
        found.append(Start(start, end, 0.0, 0.0, iterations, message, history))
        say(
            f"start {index}/{len(points)}: kp={point[0]:.4g} ki={point[1]:.4g} kd={point[2]:.4g} "
            f"-> kp={end[0]:.4g} ki={end[1]:.4g} kd={end[2]:.4g}, J={1e6 * history[-1]:.4g} "
            f"mm^2 s in {iterations} iterations ({message})"
        )
    return found


def _checked_ends(problem: TuningProblem, found: Sequence[Start]) -> list[Start]:
    """``found`` with the cost and peak of each end, simulated once more (in one batch)."""
    check = problem.evaluate(np.array([s.end for s in found]))
    return [
        replace(s, cost=float(c), peak_n=float(p))
        for s, c, p in zip(found, check.cost, check.peak_n, strict=True)
    ]


def compare_on_plant(
    scenario: Scenario, gains: dict[str, tuple[float, float, float]], settle_s: float
) -> dict[str, Metrics]:
    """Each named gain set run on ``scenario``'s full plant (its shaper, an ideal sensor).

    One batch of the offline simulator (equal to the lockstep graph); the runs share one
    residual window (``compare_metrics``).
    """
    if not isinstance(scenario.controller, PIDGains):
        raise ConfigError("the scenario's controller.type is not pid: gains need a PID")
    runs = [
        replace(
            scenario,
            controller=replace(scenario.controller, kp=kp, ki=ki, kd=kd),
            sensor=SensorModel(),
        )
        for kp, ki, kd in gains.values()
    ]
    results = simulate_batch(runs)
    return compare_metrics(
        {name: r.signals() for name, r in zip(gains, results, strict=True)}, settle_s=settle_s
    )
