"""Offline simulation: ``simulate_batch`` against a plain numpy loop and a scalar loop.

The references do the same maths as the simulator's PID case (error, rate, integral with
its clamp and conditional anti-windup, the PID law, the actuator clamp, the exact plant
step, and storing the state and effort of every step), written the plain way: a
vectorised numpy loop over the batch, and for a single run a Python loop over floats.
They are handed the shaped reference ready-made; ours is timed as a user calls it, the
reference, its shaping and the plant's discretisation included.

The ``fresh process`` comparisons time one call in a process of its own (a subprocess per
measurement: the first touch of every array is paid, as in a user's single sweep):
``simulate_metrics`` (metrics reduced as the batch runs, parallel over the batch) against
the plain numpy loop keeping running maxima instead of the trace, and ``simulate_batch``
(every sample kept) beside them. The compiled code is loaded from numba's disk cache (the
variant the timed call takes: over numba's threads from PARALLEL_MIN_BATCH runs) by a call
of that many runs x 1,000 steps before the timed one; its time is the extra
``cache_load_s``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from bench.harness import Comparison
from shaped_control.config import resolve_run
from shaped_control.core.discrete import discretize, shape_signal
from shaped_control.core.plant import TwoMassPlant
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import PARALLEL_MIN_BATCH, simulate_batch, simulate_metrics

ROOT = Path(__file__).resolve().parents[1]


def _scenarios(batch: int, run_s: float | None = None) -> list[Scenario]:
    """``batch`` copies of pid_zv with m1 spread over 4-6 kg (a sweep).

    ``run_s``: the trajectory scaled to fit a run that long (its wait phase measurable).
    """
    values = None
    if run_s is not None:
        shares = {"start_delay_s": 0.05, "ramp_s": 0.15, "wait_s": 0.4, "return_s": 0.15}
        values = {"trajectory": {name: share * run_s for name, share in shares.items()}}
        values["trajectory"]["hold_s"] = 0.2 * run_s
    base = resolve_run([ROOT / "config" / "pid_zv.yaml"], values=values).scenario
    return [
        dataclasses.replace(
            base, plant=dataclasses.replace(base.plant, m1_kg=4.0 + 2.0 * b / batch)
        )
        for b in range(batch)
    ]


class _Inputs:
    """What the references start from: the shaped reference, the plant's step, the gains."""

    def __init__(self, scenarios: list[Scenario], n_steps: int) -> None:
        first = scenarios[0]
        t_s = np.arange(n_steps) * first.dt_s
        reference = first.trajectory.sample(t_s)
        shaped = shape_signal(discretize(first.shaper, first.dt_s), reference)
        # the batch's rows follow one reference: a view, not a copy per row
        self.shaped = np.broadcast_to(shaped, (len(scenarios), n_steps, 3))
        plant = TwoMassPlant([s.plant for s in scenarios], first.dt_s)
        self.ad, self.bd = plant.substep_matrices
        gains = first.controller
        self.kp, self.ki, self.kd, self.umax = gains.kp, gains.ki, gains.kd, gains.umax_n
        self.bound = gains.integral_limit_n / gains.ki
        self.dt = first.dt_s
        self.n_steps = n_steps


def _rates(steps: int, wall: float, cpu: float) -> tuple[float, dict[str, float]]:
    """Plant steps per wall second, and per CPU second of this process (the load aside)."""
    return steps / wall, {"plant_steps_per_cpu_s": steps / cpu if cpu > 0 else 0.0}


def numpy_loop(inputs: _Inputs, *, keep: bool = True) -> tuple[float, dict[str, float]]:
    """The plain vectorised numpy loop; plant steps per second.

    ``keep``: store the state and effort of every step, else only their running maxima
    (the largest |x2 - x1| and |u|: what a loop that reduces as it runs does).
    """
    p = inputs
    batch = p.ad.shape[0]
    length = p.n_steps if keep else 1
    states = np.zeros((batch, length, 4))
    effort = np.zeros((batch, length))
    x = np.zeros((batch, 4))
    integral = np.zeros(batch)
    started, cpu = time.perf_counter(), time.process_time()
    for k in range(p.n_steps):
        if keep:
            states[:, k] = x
        else:
            np.maximum(states[:, 0, 0], np.abs(x[:, 2] - x[:, 0]), out=states[:, 0, 0])
        r = p.shaped[:, k]
        error = r[:, 0] - x[:, 0]
        rate = r[:, 1] - x[:, 1]
        trial_integral = np.clip(integral + error * p.dt, -p.bound, p.bound)
        trial = p.kp * error + p.ki * trial_integral + p.kd * rate
        winding = (np.abs(trial) > p.umax) & (np.sign(trial) == np.sign(error))
        integral = np.where(winding, integral, trial_integral)
        u = np.clip(p.kp * error + p.ki * integral + p.kd * rate, -p.umax, p.umax)
        if keep:
            effort[:, k] = u
        else:
            np.maximum(effort[:, 0], np.abs(u), out=effort[:, 0])
        x = np.einsum("bij,bj->bi", p.ad, x) + u[:, None] * p.bd
    return _rates(batch * p.n_steps, time.perf_counter() - started, time.process_time() - cpu)


def scalar_loop(inputs: _Inputs) -> tuple[float, dict[str, float]]:
    """The same maths for one run in plain Python floats; plant steps per second."""
    p = inputs
    ad = p.ad[0].tolist()
    bd = p.bd[0].tolist()
    shaped = p.shaped[0].tolist()
    kp, ki, kd, umax, bound, dt = p.kp, p.ki, p.kd, p.umax, p.bound, p.dt
    states, effort = [], []
    x0 = x1 = x2 = x3 = 0.0
    integral = 0.0
    started, cpu = time.perf_counter(), time.process_time()
    for r0, r1, _ in shaped:
        states.append((x0, x1, x2, x3))
        error, rate = r0 - x0, r1 - x1
        trial_integral = min(max(integral + error * dt, -bound), bound)
        trial = kp * error + ki * trial_integral + kd * rate
        if not (abs(trial) > umax and (trial > 0) == (error > 0) and error != 0.0):
            integral = trial_integral
        u = min(max(kp * error + ki * integral + kd * rate, -umax), umax)
        effort.append(u)
        a0, a1, a2, a3 = ad
        x0, x1, x2, x3 = (
            a0[0] * x0 + a0[1] * x1 + a0[2] * x2 + a0[3] * x3 + u * bd[0],
            a1[0] * x0 + a1[1] * x1 + a1[2] * x2 + a1[3] * x3 + u * bd[1],
            a2[0] * x0 + a2[1] * x1 + a2[2] * x2 + a2[3] * x3 + u * bd[2],
            a3[0] * x0 + a3[1] * x1 + a3[2] * x2 + a3[3] * x3 + u * bd[3],
        )
    return _rates(p.n_steps, time.perf_counter() - started, time.process_time() - cpu)


def ours(
    scenarios: list[Scenario], n_steps: int, *, compiled: bool
) -> tuple[float, dict[str, float]]:
    """``simulate_batch`` as a user calls it; plant steps per second."""
    started, cpu = time.perf_counter(), time.process_time()
    simulate_batch(scenarios, n_steps, compiled=compiled)
    return _rates(
        len(scenarios) * n_steps, time.perf_counter() - started, time.process_time() - cpu
    )


#: What a fresh process can time: the name given to ``fresh`` and what it runs.
FRESH = ("metrics", "trace", "numpy")


def fresh(what: str, batch: int, n_steps: int) -> tuple[float, dict[str, float]]:
    """One first call of ``what`` (see FRESH) in a process of its own; plant steps/s."""
    code = f"from bench.offline import _fresh_main; _fresh_main({what!r}, {batch}, {n_steps})"
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        raise RuntimeError(f"fresh {what} run failed: {done.stderr.strip()[-500:]}")
    rate, extras = json.loads(done.stdout.strip().splitlines()[-1])
    return rate, extras


def _fresh_main(what: str, batch: int, n_steps: int) -> None:
    """In the fresh process: build the batch, load the compiled code, time one call."""
    scenarios = _scenarios(batch, run_s=n_steps * 1e-3)
    if what == "numpy":
        measured = numpy_loop(_Inputs(scenarios, n_steps), keep=False)
    else:
        # load numba's cache (the variant the timed call takes) and its threads: small arrays
        loading = time.perf_counter()
        warm = _scenarios(min(batch, PARALLEL_MIN_BATCH), run_s=1.0)
        (simulate_metrics if what == "metrics" else simulate_batch)(warm, 1000)
        loading = time.perf_counter() - loading
        started, cpu = time.perf_counter(), time.process_time()
        if what == "metrics":
            simulate_metrics(scenarios, n_steps)
        else:
            simulate_batch(scenarios, n_steps)
        wall, cpu = time.perf_counter() - started, time.process_time() - cpu
        measured = _rates(batch * n_steps, wall, cpu)
        measured[1]["cache_load_s"] = loading
    print(json.dumps(measured))


#: The most plant steps the every-sample reference is run for (about 65 bytes a step).
TRACE_STEPS = 30_000_000


def _fresh_comparisons(batches: list[int], plant_steps: int) -> list[Comparison]:
    """Batches of 100 and more, a first call each in a fresh process (and 100,000 in full).

    A run is a sweep's row: 10 s (10,000 steps), 2 s at batch 100,000, or longer where
    ``plant_steps`` allows; the setup (a discrete plant per row) is timed with the run.
    """
    sizes = [b for b in batches if b >= 100] + ([100_000] if max(batches) >= 10_000 else [])
    found = []
    for batch in sizes:
        n_steps = max(min(plant_steps // batch, 100_000), 10_000 if batch <= 10_000 else 2_000)
        numpy_reference = functools.partial(fresh, "numpy", batch, n_steps)
        references = {"plain numpy loop, reducing": numpy_reference}
        if batch * n_steps <= TRACE_STEPS:
            references["our simulate_batch (every sample)"] = functools.partial(
                fresh, "trace", batch, n_steps
            )
        found.append(
            Comparison(
                name=f"offline simulate_metrics, batch {batch}, fresh process",
                unit="plant steps/s",
                ours=functools.partial(fresh, "metrics", batch, n_steps),
                references=references,
                target=">= 2 x plain numpy" + (", >= 5e7 steps/s" if batch == 10_000 else ""),
                target_ratio=2.0,
                target_value=5e7 if batch == 10_000 else None,
                notes=f"{n_steps} steps of pid_zv (trajectory scaled to the run), m1 swept "
                "over 4-6 kg; one call per fresh process, ours includes its setup",
            )
        )
    return found


def comparisons(batches: list[int], plant_steps: int) -> list[Comparison]:
    """One comparison per batch size; each run does about ``plant_steps`` plant steps."""
    found = []
    simulate_batch(_scenarios(1), 10)  # compile (or load the compiled loop) before timing
    for batch in batches:
        n_steps = min(max(200, plant_steps // batch), 20_000)
        scenarios = _scenarios(batch)
        inputs = _Inputs(scenarios, n_steps)
        references = {"plain numpy loop": lambda i=inputs: numpy_loop(i)}
        if batch == 1:
            references = {"scalar Python loop": lambda i=inputs: scalar_loop(i), **references}
        references["our numpy loop"] = lambda s=scenarios, n=n_steps: ours(s, n, compiled=False)
        found.append(
            Comparison(
                name=f"offline simulate_batch, batch {batch}",
                unit="plant steps/s",
                ours=lambda s=scenarios, n=n_steps: ours(s, n, compiled=True),
                references=references,
                target=">= 1 x scalar loop"
                if batch == 1
                else ">= 0.5 x plain numpy" + (", >= 1e7 steps/s" if batch >= 1000 else ""),
                target_ratio=1.0 if batch == 1 else 0.5,
                target_value=1e7 if batch >= 1000 else None,
                notes=f"{n_steps} steps of pid_zv, m1 swept over 4-6 kg; ours includes its setup",
            )
        )
    return found + _fresh_comparisons(batches, plant_steps)
