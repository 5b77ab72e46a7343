"""Offline simulation: ``simulate_batch`` against a plain numpy loop and a scalar loop.

The references do the same maths as the simulator's PID case (error, rate, integral with
its clamp and conditional anti-windup, the PID law, the actuator clamp, the exact plant
step, and storing the state and effort of every step), written the plain way: a
vectorised numpy loop over the batch, and for a single run a Python loop over floats.
They are handed the shaped reference ready-made; ours is timed as a user calls it, the
reference, its shaping and the plant's discretisation included.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from bench.harness import Comparison
from shaped_control.config import resolve_run
from shaped_control.core.discrete import discretize, shape_signal
from shaped_control.core.plant import TwoMassPlant
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import simulate_batch

ROOT = Path(__file__).resolve().parents[1]


def _scenarios(batch: int) -> list[Scenario]:
    """``batch`` copies of pid_zv with m1 spread over 4-6 kg (a sweep)."""
    base = resolve_run([ROOT / "config" / "pid_zv.yaml"]).scenario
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
        self.shaped = np.ascontiguousarray(
            np.broadcast_to(
                shape_signal(discretize(first.shaper, first.dt_s), reference),
                (len(scenarios), n_steps, 3),
            )
        )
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


def numpy_loop(inputs: _Inputs) -> tuple[float, dict[str, float]]:
    """The plain vectorised numpy loop; plant steps per second."""
    p = inputs
    batch = p.ad.shape[0]
    states = np.empty((batch, p.n_steps, 4))
    effort = np.empty((batch, p.n_steps))
    x = np.zeros((batch, 4))
    integral = np.zeros(batch)
    started, cpu = time.perf_counter(), time.process_time()
    for k in range(p.n_steps):
        states[:, k] = x
        r = p.shaped[:, k]
        error = r[:, 0] - x[:, 0]
        rate = r[:, 1] - x[:, 1]
        trial_integral = np.clip(integral + error * p.dt, -p.bound, p.bound)
        trial = p.kp * error + p.ki * trial_integral + p.kd * rate
        winding = (np.abs(trial) > p.umax) & (np.sign(trial) == np.sign(error))
        integral = np.where(winding, integral, trial_integral)
        u = np.clip(p.kp * error + p.ki * integral + p.kd * rate, -p.umax, p.umax)
        effort[:, k] = u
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
    return found
