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
def _sensed(value: float, std: float, normal: float, step: float) -> float:
    """One channel as the sensor reports it: noise, then quantisation (half to even)."""
    value = value + std * normal
    if step > 0.0:
        value = np.rint(value / step) * step
    return value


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
def _limited(command: float, umax: float, limit: float) -> tuple[float, float, bool]:
    """The law's ``command`` made finite, the effort applied for it, and whether it clamped."""
    finite = command if math.isfinite(command) else 0.0
    limited = min(max(finite, -umax), umax)
    applied = min(max(limited, -limit), limit)
    return finite, applied, abs(finite) >= umax or applied != limited


@njit(cache=_CACHE, inline="always")
def _stepped(  # noqa: PLR0917
    ad: Array, bd: Array, b: int, substeps: int, u: float,
    x0: float, x1: float, x2: float, x3: float,
) -> tuple[float, float, float, float]:  # fmt: skip
    """The plant's state one period later, as ``TwoMassPlant.step`` computes it.

    The four products are paired as numpy's einsum pairs them: bit for bit the same sums.
    """
    for _ in range(substeps):
        y0 = (
            (ad[b, 0, 0] * x0 + ad[b, 0, 2] * x2) + (ad[b, 0, 1] * x1 + ad[b, 0, 3] * x3)
        ) + u * bd[b, 0]
        y1 = (
            (ad[b, 1, 0] * x0 + ad[b, 1, 2] * x2) + (ad[b, 1, 1] * x1 + ad[b, 1, 3] * x3)
        ) + u * bd[b, 1]
        y2 = (
            (ad[b, 2, 0] * x0 + ad[b, 2, 2] * x2) + (ad[b, 2, 1] * x1 + ad[b, 2, 3] * x3)
        ) + u * bd[b, 2]
        y3 = (
            (ad[b, 3, 0] * x0 + ad[b, 3, 2] * x2) + (ad[b, 3, 1] * x1 + ad[b, 3, 3] * x3)
        ) + u * bd[b, 3]
        x0, x1, x2, x3 = y0, y1, y2, y3
    return x0, x1, x2, x3


@njit(cache=_CACHE)
def _pid_element(  # noqa: PLR0917
    b: int, k_from: int, k_to: int, k0: int, started: bool, shaped: Array, rows: Array,
    normals: Array, std: Array, step: Array, ad: Array, bd: Array, substeps: int,
    limit: Array, gains: Array, on_error: bool, dt: float, integral: Array,
    derivative: Array, state: Array, states: Array, measured: Array, effort: Array,
    commands: Array, saturated: Array,
) -> bool:  # fmt: skip
    """Steps k_from..k_to-1 of element b, in local variables; whether it took a sample."""
    kp, ki, kd, filter_s, bound, umax = (
        gains[0, b], gains[1, b], gains[2, b], gains[3, b], gains[4, b], gains[5, b],
    )  # fmt: skip
    alpha = dt / (filter_s + dt)
    x0, x1, x2, x3 = state[b, 0], state[b, 1], state[b, 2], state[b, 3]
    held_integral, held_derivative = integral[b], derivative[b]
    row, cap = rows[b], limit[b]
    kept = False
    for k in range(k_from, k_to):
        states[b, k, 0], states[b, k, 1], states[b, k, 2], states[b, k, 3] = x0, x1, x2, x3
        y0 = _sensed(x0, std[b, 0], normals[b, k - k0, 0], step[b, 0])
        y1 = _sensed(x1, std[b, 1], normals[b, k - k0, 1], step[b, 1])
        measured[b, k, 0], measured[b, k, 1] = y0, y1
        r0, r1, r2 = shaped[row, k, 0], shaped[row, k, 1], shaped[row, k, 2]
        sane = _sane(r0, r1, r2, y0, y1)
        if not sane:
            r0, r1, r2, y0, y1 = 0.0, 0.0, 0.0, 0.0, 0.0
        error = r0 - y0
        rate = r1 - y1 if on_error else -y1
        new_derivative = held_derivative + alpha * (rate - held_derivative) if started else rate
        new_integral = min(max(held_integral + error * dt, -bound), bound)
        trial = kp * error + ki * new_integral + kd * new_derivative
        if abs(trial) > umax and np.sign(trial) == np.sign(error):
            new_integral = held_integral
        command = 0.0
        if sane and math.isfinite(new_derivative) and math.isfinite(new_integral):
            kept = True
            held_derivative, held_integral = new_derivative, new_integral
            command = kp * error + ki * new_integral + kd * new_derivative
        finite, applied, clamped = _limited(command, umax, cap)
        commands[b, k], effort[b, k], saturated[b, k] = finite, applied, clamped
        x0, x1, x2, x3 = _stepped(ad, bd, b, substeps, applied, x0, x1, x2, x3)
    state[b, 0], state[b, 1], state[b, 2], state[b, 3] = x0, x1, x2, x3
    integral[b], derivative[b] = held_integral, held_derivative
    return kept


@njit(cache=_CACHE)
def pid_steps(  # noqa: PLR0917
    k0: int, k1: int, shaped: Array, rows: Array, normals: Array, std: Array, step: Array,
    ad: Array, bd: Array, substeps: int, limit: Array,
    gains: Array, on_error: bool, dt: float, integral: Array, derivative: Array, started: Array,
    state: Array, states: Array, measured: Array, effort: Array, commands: Array,
    saturated: Array,
) -> None:  # fmt: skip
    """Steps k0..k1-1 of a PID batch; ``gains`` rows: kp, ki, kd, filter_s, bound, umax.

    Element b follows the shaped reference ``shaped[rows[b]]``; ``integral``,
    ``derivative`` (B,) and ``started`` (1,) are the controller's state, ``state`` (B, 4)
    the plant's; ``normals`` (B, k1 - k0, 2) the sensors' draws. The batch shares one
    ``started`` (the first sample taken by any element starts the derivative filter of
    all, as in PIDController): steps run across the batch until it is set, then element
    by element, each over the whole chunk.
    """
    batch = state.shape[0]
    k = k0
    while k < k1 and not started[0]:
        kept = False
        for b in range(batch):
            kept |= _pid_element(
                b, k, k + 1, k0, False, shaped, rows, normals, std, step, ad, bd, substeps,
                limit, gains, on_error, dt, integral, derivative,
                state, states, measured, effort, commands, saturated,
            )  # fmt: skip
        started[0] = kept
        k += 1
    for b in range(batch):
        _pid_element(
            b, k, k1, k0, True, shaped, rows, normals, std, step, ad, bd, substeps,
            limit, gains, on_error, dt, integral, derivative,
            state, states, measured, effort, commands, saturated,
        )  # fmt: skip


@njit(cache=_CACHE)
def smc_steps(  # noqa: PLR0917
    k0: int, k1: int, shaped: Array, rows: Array, normals: Array, std: Array, step: Array,
    ad: Array, bd: Array, substeps: int, limit: Array,
    gains: Array, bounds: Array, saturating: bool,
    state: Array, states: Array, measured: Array, effort: Array, commands: Array,
    saturated: Array,
) -> None:  # fmt: skip
    """Steps k0..k1-1 of an SMC batch; ``gains`` rows: lambda, eta, Phi, umax (per element).

    ``bounds``: m1, k1, b1 nominal and half-width (shared by the batch); ``saturating``:
    the boundary-layer saturation (else the sign). The elements are independent: each
    runs the whole chunk in turn, in local variables.
    """
    m1n, m1h, k1n, k1h, b1n, b1h = bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5]
    for b in range(state.shape[0]):
        lam, eta, phi, umax = gains[0, b], gains[1, b], gains[2, b], gains[3, b]
        x0, x1, x2, x3 = state[b, 0], state[b, 1], state[b, 2], state[b, 3]
        row, cap = rows[b], limit[b]
        for k in range(k0, k1):
            states[b, k, 0], states[b, k, 1], states[b, k, 2], states[b, k, 3] = x0, x1, x2, x3
            y0 = _sensed(x0, std[b, 0], normals[b, k - k0, 0], step[b, 0])
            y1 = _sensed(x1, std[b, 1], normals[b, k - k0, 1], step[b, 1])
            measured[b, k, 0], measured[b, k, 1] = y0, y1
            r0, r1, r2 = shaped[row, k, 0], shaped[row, k, 1], shaped[row, k, 2]
            sane = _sane(r0, r1, r2, y0, y1)
            if not sane:
                r0, r1, r2, y0, y1 = 0.0, 0.0, 0.0, 0.0, 0.0
            err = y0 - r0
            err_rate = y1 - r1
            surface = err_rate + lam * err
            nominal = k1n * y0 + b1n * y1 + m1n * r2 - m1n * lam * err_rate
            bound = k1h * abs(y0) + b1h * abs(y1) + m1h * abs(r2) + m1h * lam * abs(err_rate)
            switch = min(max(surface / phi, -1.0), 1.0) if saturating else np.sign(surface)
            command = nominal - (bound + eta) * switch if sane else 0.0
            finite, applied, clamped = _limited(command, umax, cap)
            commands[b, k], effort[b, k], saturated[b, k] = finite, applied, clamped
            x0, x1, x2, x3 = _stepped(ad, bd, b, substeps, applied, x0, x1, x2, x3)
        state[b, 0], state[b, 1], state[b, 2], state[b, 3] = x0, x1, x2, x3
