"""The two-mass plant of the paper (Fig. 3, eqs. 4-5), its actuator and its sensor.

Mass 1 carries the actuator and is measured; mass 2 hangs on it through a light spring and
damper, and is the mode no sensor sees. State order: [x1, v1, x2, v2] in m and m/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from shaped_control.core.compiled_loop import actuated, plant_step, quantised, sensed
from shaped_control.core.errors import ConfigError, require_non_negative, require_positive
from shaped_control.core.shapers import Mode


@dataclass(frozen=True)
class TwoMassParams:
    """Masses (kg), springs (N/m) and dampers (N s/m); defaults are the paper's Table I."""

    m1_kg: float = 5.0
    m2_kg: float = 0.1
    k1_n_m: float = 5.5
    k2_n_m: float = 10.0
    b1_n_s_m: float = 0.9
    b2_n_s_m: float = 0.1

    def __post_init__(self) -> None:
        context = "the two-mass plant"
        for name in ("m1_kg", "m2_kg", "k2_n_m"):
            require_positive(name, getattr(self, name), context)
        for name in ("k1_n_m", "b1_n_s_m", "b2_n_s_m"):
            require_non_negative(name, getattr(self, name), context)

    @property
    def second_mode(self) -> Mode:
        """The mode of mass 2 on its spring: wn = sqrt(k2/m2), zeta = b2 / (2 sqrt(k2 m2))."""
        wn = math.sqrt(self.k2_n_m / self.m2_kg)
        return Mode(wn, self.b2_n_s_m / (2.0 * math.sqrt(self.k2_n_m * self.m2_kg)))

    def state_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous-time A (4x4) and B (4,) of x' = A x + B u."""
        return state_matrices(
            self.m1_kg, self.m2_kg, self.k1_n_m, self.k2_n_m, self.b1_n_s_m, self.b2_n_s_m
        )


def state_matrices(  # noqa: PLR0917
    m1: ArrayLike, m2: ArrayLike, k1: ArrayLike, k2: ArrayLike, b1: ArrayLike, b2: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """A (..., 4, 4) and B (..., 4) of x' = A x + B u, for parameters as floats or arrays.

    Each entry is the same float operation for one plant or for an array of them.
    """
    m1, m2, k1, k2, b1, b2 = (np.asarray(value, dtype=float) for value in (m1, m2, k1, k2, b1, b2))
    zero, one = np.zeros_like(m1), np.ones_like(m1)
    rows = (
        (zero, one, zero, zero),
        (-(k1 + k2) / m1, -(b1 + b2) / m1, k2 / m1, b2 / m1),
        (zero, zero, zero, one),
        (k2 / m2, b2 / m2, -k2 / m2, -b2 / m2),
    )
    a = np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)
    return a, np.stack((zero, 1.0 / m1, zero, zero), axis=-1)


def zoh(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of (A, B) over dt_s (matrix exponential).

    A (..., n, n) and B (..., n): one system, or a stack of them (``expm_each``).
    """
    n = a.shape[-1]
    block = np.zeros((*a.shape[:-2], n + 1, n + 1))
    block[..., :n, :n] = a
    block[..., :n, n] = b
    expm = expm_each(block * dt_s)
    return expm[..., :n, :n], expm[..., :n, n]


def expm_each(matrices: np.ndarray) -> np.ndarray:
    """``scipy.linalg.expm`` of a matrix or of each of a stack (..., m, m), bit for bit.

    scipy loops over a stack in Python, tens of microseconds a matrix. This calls the
    same two compiled steps of scipy's (the Pade structure, then U and V) on each matrix
    and squares each group of equal scaling at once (numpy's stacked product is the same
    product per matrix). What scipy treats apart (a triangular matrix), or a failure, goes
    to ``scipy.linalg.expm`` itself, as does everything if those steps move in scipy.
    """
    try:
        from scipy.linalg._matfuncs_expm import (  # noqa: PLC0415 (private to scipy, pinned)
            pade_UV_calc,
            pick_pade_structure,
        )
    except ImportError:
        return scipy.linalg.expm(matrices)
    stack = matrices.reshape(-1, *matrices.shape[-2:])
    out, squarings = np.empty_like(stack), np.zeros(len(stack), dtype=np.int64)
    general = np.tril(stack, -1).any(axis=(1, 2)) & np.triu(stack, 1).any(axis=(1, 2))
    work = np.empty((5, *stack.shape[1:]))  # scipy's working memory, reused as scipy does
    for i in np.flatnonzero(general):
        work[0] = stack[i]
        order, squarings[i] = pick_pade_structure(work)
        if order < 0 or pade_UV_calc(work, order) != 0:
            general[i] = False  # scipy raises its own error for it below
        out[i] = work[0]
    for count in set(squarings[general].tolist()):
        group = np.flatnonzero(general & (squarings == count))
        squared = out[group]
        for _ in range(count):
            squared = squared @ squared
        out[group] = squared
    if not general.all():
        out[~general] = scipy.linalg.expm(stack[~general])
    return out.reshape(matrices.shape)


def _exact_steps(batch: Sequence[TwoMassParams], dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The exact (zero-order hold) steps of ``batch``: (B, 4, 4) and (B, 4).

    One matrix exponential per distinct parameter set (a sweep over gains shares one
    plant), all at once (``expm_each``: the bits of one ``zoh`` per plant). Extreme values
    inside the table (a mass of 1e-70 kg: a mode of 1e35 rad/s) would step a state at rest
    to NaN, or make an exact step grow (eigenvalues beyond 1: the matrix exponential lost
    to round-off); they are refused here, by name, instead.
    """
    distinct = list(dict.fromkeys(batch))
    columns = np.array(
        [(p.m1_kg, p.m2_kg, p.k1_n_m, p.k2_n_m, p.b1_n_s_m, p.b2_n_s_m) for p in distinct],
        dtype=float,
    ).T
    with np.errstate(all="ignore"):
        ad, bd = (np.ascontiguousarray(m) for m in zoh(*state_matrices(*columns), dt_s))
        finite = np.isfinite(ad).all(axis=(1, 2)) & np.isfinite(bd).all(axis=1)
        # a passive plant never grows at rest: a step that does is round-off, not physics
        passive = finite.copy()
        passive[finite] = np.abs(np.linalg.eigvals(ad[finite])).max(axis=1) <= 1.0 + 1e-6
    if not passive.all():
        params = distinct[int(np.flatnonzero(~passive)[0])]
        raise ConfigError(
            f"the plant m1_kg={params.m1_kg:g}, m2_kg={params.m2_kg:g}, "
            f"k1_n_m={params.k1_n_m:g}, k2_n_m={params.k2_n_m:g} cannot be stepped exactly "
            f"at {dt_s:g} s (its exact step is not finite, or grows): use masses and "
            "stiffnesses of a physical scale"
        )
    if len(distinct) == len(batch):
        return ad, bd
    rows = {params: row for row, params in enumerate(distinct)}
    which = np.array([rows[params] for params in batch])
    return ad[which], bd[which]


class TwoMassPlant:
    """Exact discrete-time two-mass plant, for one parameter set or a batch of them.

    ``step`` holds the effort constant over ``dt_s`` and integrates exactly, in
    ``substeps`` equal exact sub-steps. A batch of B parameter sets steps states of shape
    (B, 4) with efforts of shape (B,) in one call.
    """

    def __init__(
        self, params: TwoMassParams | Sequence[TwoMassParams], dt_s: float, substeps: int = 1
    ) -> None:
        require_positive("dt_s", dt_s, "the plant")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ConfigError(
                f"substeps={substeps!r} is out of range for the plant: expected an integer >= 1"
            )
        self.params = params
        self.dt_s = float(dt_s)
        self.substeps = substeps
        batch = [params] if isinstance(params, TwoMassParams) else list(params)
        self._ad, self._bd = _exact_steps(batch, self.dt_s / substeps)
        if isinstance(params, TwoMassParams):
            self._ad, self._bd = self._ad[0], self._bd[0]
            #: ``step_one``'s sub-step as plain floats: Ad's rows and Bd
            self._floats = tuple(map(tuple, self._ad.tolist())), tuple(self._bd.tolist())

    @property
    def substep_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """The exact sub-step x' = Ad x + Bd u: Ad (4, 4) and Bd (4,), or (B, 4, 4), (B, 4)."""
        return self._ad, self._bd

    def step_one(self, state: Sequence[float], effort_n: float) -> tuple[float, ...]:
        """``step`` of a single plant in plain floats (the plant node, once a step)."""
        ad, bd = self._floats
        return plant_step(ad, bd, self.substeps, float(effort_n), *map(float, state))

    def initial_state(self, x1_m: float = 0.0) -> np.ndarray:
        """State at rest with both masses at ``x1_m`` (batched when built with a batch)."""
        state = np.zeros(self._bd.shape)
        state[..., 0] = x1_m
        state[..., 2] = x1_m
        return state

    def step(self, state: np.ndarray, effort_n: float | np.ndarray) -> np.ndarray:
        """The state one period later, with ``effort_n`` held on mass 1."""
        u = np.asarray(effort_n, dtype=float)[..., None]
        x = np.asarray(state, dtype=float)
        for _ in range(self.substeps):
            x = np.einsum("...ij,...j->...i", self._ad, x) + u * self._bd
        return x


def actuate(
    command_n: float | np.ndarray, umax_n: float | np.ndarray
) -> tuple[float | np.ndarray, bool | np.ndarray]:
    """The effort applied for ``command_n`` (clamped to +-umax_n) and whether it clamped.

    The actuator is the plant's: its limit holds whatever the controller asked. A float
    takes the scalar path (the plant node, once a step: no numpy call); a batch's array is
    clamped elementwise (the simulator). Clamped means the applied effort is not the command.
    """
    if not isinstance(command_n, np.ndarray):
        return actuated(command_n, umax_n)
    applied = np.minimum(np.maximum(command_n, -umax_n), umax_n)
    return applied, applied != command_n


@dataclass(frozen=True)
class SensorModel:
    """Measurement of mass 1: Gaussian noise (std) and quantisation step, 0 meaning none."""

    noise_pos_m: float = 0.0
    noise_vel_m_s: float = 0.0
    resolution_m: float = 0.0
    resolution_m_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("noise_pos_m", "noise_vel_m_s", "resolution_m", "resolution_m_s"):
            require_non_negative(name, getattr(self, name), "the sensor")


def quantise(reading: np.ndarray, step: np.ndarray) -> np.ndarray:
    """``reading`` rounded to multiples of ``step`` where the step is positive (half to even)."""
    safe = np.where(step > 0.0, step, 1.0)
    return np.where(step > 0.0, np.round(reading / safe) * safe, reading)


class Sensor:
    """Measures x1 and v1 from a state: noise first (seeded, reproducible), then quantisation."""

    def __init__(self, model: SensorModel) -> None:
        self.model = model
        self._rng = np.random.default_rng(model.seed)
        self._std = np.array([model.noise_pos_m, model.noise_vel_m_s])
        self._step = np.array([model.resolution_m, model.resolution_m_s])

    def measure_one(self, state: Sequence[float]) -> tuple[float, float]:
        """``measure`` of one state in plain floats (the plant node, once a step)."""
        x1, v1 = float(state[0]), float(state[1])
        model = self.model
        if model.noise_pos_m or model.noise_vel_m_s:
            n1, n2 = self._rng.standard_normal(2).tolist()
            return (
                sensed(x1, model.noise_pos_m, n1, model.resolution_m),
                sensed(v1, model.noise_vel_m_s, n2, model.resolution_m_s),
            )
        return quantised(x1, model.resolution_m), quantised(v1, model.resolution_m_s)

    def measure(self, state: np.ndarray) -> np.ndarray:
        """(x1, v1) as the sensor reports them: shape (2,) or (B, 2)."""
        reading = np.array(np.asarray(state, dtype=float)[..., :2])
        if self._std.any():
            reading = reading + self._std * self._rng.standard_normal(reading.shape)
        if self._step.any():
            reading = quantise(reading, self._step)
        return reading


class SensorBatch:
    """The sensors of a batch of runs, measured in one call (the offline simulator).

    Each sensor keeps its own seeded stream: ``normals`` draws the next pairs of each noisy
    one at once, the very numbers that ``Sensor.measure`` draws one pair per step (a
    generator's draws do not depend on how they are split), zeros for a quiet one.
    """

    def __init__(self, models: Sequence[SensorModel]) -> None:
        values = [
            (m.noise_pos_m, m.noise_vel_m_s, m.resolution_m, m.resolution_m_s) for m in models
        ]
        columns = np.array(values, dtype=float).reshape(len(models), 4)
        self.std, self.step = columns[:, :2].copy(), columns[:, 2:].copy()
        noisy = self.std.any(axis=1)
        self._rngs = [(b, np.random.default_rng(models[b].seed)) for b in np.flatnonzero(noisy)]
        #: each sensor's row of ``noisy_normals``: -1 for a quiet one (it draws nothing)
        self.noisy = np.full(len(models), -1, dtype=np.int64)
        self.noisy[noisy] = np.arange(len(self._rngs))

    def noisy_normals(self, n_steps: int) -> np.ndarray:
        """The noisy sensors' next standard normals, (noisy sensors, n_steps, 2), in order."""
        out = np.empty((len(self._rngs), n_steps, 2))
        for row, (_, rng) in enumerate(self._rngs):
            out[row] = rng.standard_normal((n_steps, 2))
        return out

    def normals(self, n_steps: int) -> np.ndarray:
        """Standard normals (B, n_steps, 2) for the next ``n_steps`` measurements."""
        out = np.zeros((len(self.std), n_steps, 2))
        out[self.noisy >= 0] = self.noisy_normals(n_steps)
        return out

    def measure(self, state: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """(x1, v1) of each state (B, 4) as its sensor reports them, given its normals (B, 2)."""
        return quantise(state[:, :2] + self.std * normals, self.step)
