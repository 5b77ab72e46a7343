"""The offline simulator's time loop, compiled with numba: sensor, PID or SMC, actuator, plant.

It is the compiled twin of the numpy loop in ``simulation`` (``Sensor``/``SensorBatch``,
``PIDController``/``SMCController``, ``actuate``, ``TwoMassPlant.step``): the same
operations in the same order, element by element, so the two agree to round-off (a test
holds them within 1e-12). Why a compiler: a step of the numpy loop is some fifty numpy
calls of a few microseconds each whatever the batch, so a batch of 1,000 cannot reach
1e7 plant steps/s, and a single run pays the same fifty calls for one element; compiled,
a plant step costs tens of nanoseconds. Each kernel runs the steps ``k0`` to ``k1 - 1``
in place on the arrays it is given; the end rule stays with the caller.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shaped_control.core.controllers import SIGNAL_LIMIT

Array = np.ndarray
_CACHE = True  # compiled once per machine (numba's cache next to this file, or the user's)


@njit(cache=_CACHE, inline="always")
def _measure(  # noqa: PLR0917
    state: Array, std: Array, step: Array, normals: Array, b: int, j: int, out: Array
) -> None:
    """x1, v1 of element ``b`` as its sensor reports them (noise, then quantisation)."""
    for i in range(2):
        value = state[b, i] + std[b, i] * normals[b, j, i]
        if step[b, i] > 0.0:
            value = np.rint(value / step[b, i]) * step[b, i]
        out[i] = value


@njit(cache=_CACHE, inline="always")
def _sane(r0: float, r1: float, r2: float, y0: float, y1: float) -> bool:
    """Every input finite and within +-SIGNAL_LIMIT (NaN compares False)."""
    return (
        abs(r0) <= SIGNAL_LIMIT
        and abs(r1) <= SIGNAL_LIMIT
        and abs(r2) <= SIGNAL_LIMIT
        and abs(y0) <= SIGNAL_LIMIT
        and abs(y1) <= SIGNAL_LIMIT
    )


@njit(cache=_CACHE, inline="always")
def _apply(  # noqa: PLR0917
    state: Array, ad: Array, bd: Array, substeps: int, b: int, command: float, umax: float,
    limit: float, k: int, effort: Array, commands: Array, saturated: Array,
) -> None:  # fmt: skip
    """Limit the law's ``command`` (controller, then actuator), record it and step the plant."""
    finite = command if math.isfinite(command) else 0.0
    limited = min(max(finite, -umax), umax)
    applied = min(max(limited, -limit), limit)
    commands[b, k] = command
    effort[b, k] = applied
    saturated[b, k] = abs(finite) >= umax or applied != limited
    for _ in range(substeps):
        x0, x1, x2, x3 = state[b, 0], state[b, 1], state[b, 2], state[b, 3]
        for i in range(4):
            state[b, i] = (  # paired as numpy's einsum sums four terms: bit for bit here
                (ad[b, i, 0] * x0 + ad[b, i, 2] * x2) + (ad[b, i, 1] * x1 + ad[b, i, 3] * x3)
            ) + applied * bd[b, i]


@njit(cache=_CACHE)
def pid_steps(  # noqa: PLR0917
    k0: int, k1: int, shaped: Array, normals: Array, std: Array, step: Array, ad: Array,
    bd: Array, substeps: int, limit: Array,
    gains: Array, on_error: bool, dt: float, integral: Array, derivative: Array, started: Array,
    state: Array, states: Array, measured: Array, effort: Array, commands: Array,
    saturated: Array,
) -> None:  # fmt: skip
    """Steps k0..k1-1 of a PID batch; ``gains`` rows: kp, ki, kd, filter_s, bound, umax.

    ``integral``, ``derivative`` (B,) and ``started`` (1,) are the controller's state,
    ``state`` (B, 4) the plant's; ``normals`` (B, k1 - k0, 2) the sensors' draws.
    """
    batch = state.shape[0]
    y = np.empty(2)
    for k in range(k0, k1):
        any_kept = False
        for b in range(batch):
            for i in range(4):
                states[b, k, i] = state[b, i]
            _measure(state, std, step, normals, b, k - k0, y)
            measured[b, k, 0], measured[b, k, 1] = y[0], y[1]
            r0, r1, r2, y0, y1 = shaped[b, k, 0], shaped[b, k, 1], shaped[b, k, 2], y[0], y[1]
            sane = _sane(r0, r1, r2, y0, y1)
            if not sane:
                r0, r1, r2, y0, y1 = 0.0, 0.0, 0.0, 0.0, 0.0
            kp, ki, kd, filter_s, bound, umax = (
                gains[0, b], gains[1, b], gains[2, b], gains[3, b], gains[4, b], gains[5, b],
            )  # fmt: skip
            error = r0 - y0
            rate = r1 - y1 if on_error else -y1
            if started[0]:
                alpha = dt / (filter_s + dt)
                new_derivative = derivative[b] + alpha * (rate - derivative[b])
            else:
                new_derivative = rate
            new_integral = min(max(integral[b] + error * dt, -bound), bound)
            trial = kp * error + ki * new_integral + kd * new_derivative
            if abs(trial) > umax and np.sign(trial) == np.sign(error):
                new_integral = integral[b]
            keep = sane and math.isfinite(new_derivative) and math.isfinite(new_integral)
            command = 0.0
            if keep:
                any_kept = True
                derivative[b], integral[b] = new_derivative, new_integral
                command = kp * error + ki * new_integral + kd * new_derivative
            _apply(
                state, ad, bd, substeps, b, command, umax, limit[b], k, effort, commands, saturated
            )
        started[0] = started[0] or any_kept


@njit(cache=_CACHE)
def smc_steps(  # noqa: PLR0917
    k0: int, k1: int, shaped: Array, normals: Array, std: Array, step: Array, ad: Array,
    bd: Array, substeps: int, limit: Array,
    gains: Array, bounds: Array, saturating: bool,
    state: Array, states: Array, measured: Array, effort: Array, commands: Array,
    saturated: Array,
) -> None:  # fmt: skip
    """Steps k0..k1-1 of an SMC batch; ``gains`` rows: lambda, eta, Phi, umax (per element).

    ``bounds``: m1, k1, b1 nominal and half-width (shared by the batch); ``saturating``:
    the boundary-layer saturation (else the sign).
    """
    batch = state.shape[0]
    m1n, m1h, k1n, k1h, b1n, b1h = bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5]
    y = np.empty(2)
    for k in range(k0, k1):
        for b in range(batch):
            for i in range(4):
                states[b, k, i] = state[b, i]
            _measure(state, std, step, normals, b, k - k0, y)
            measured[b, k, 0], measured[b, k, 1] = y[0], y[1]
            r0, r1, r2, x1, v1 = shaped[b, k, 0], shaped[b, k, 1], shaped[b, k, 2], y[0], y[1]
            sane = _sane(r0, r1, r2, x1, v1)
            if not sane:
                r0, r1, r2, x1, v1 = 0.0, 0.0, 0.0, 0.0, 0.0
            lam, eta, phi, umax = gains[0, b], gains[1, b], gains[2, b], gains[3, b]
            err = x1 - r0
            err_rate = v1 - r1
            surface = err_rate + lam * err
            nominal = k1n * x1 + b1n * v1 + m1n * r2 - m1n * lam * err_rate
            bound = k1h * abs(x1) + b1h * abs(v1) + m1h * abs(r2) + m1h * lam * abs(err_rate)
            switch = min(max(surface / phi, -1.0), 1.0) if saturating else np.sign(surface)
            command = nominal - (bound + eta) * switch if sane else 0.0
            _apply(
                state, ad, bd, substeps, b, command, umax, limit[b], k, effort, commands, saturated
            )
