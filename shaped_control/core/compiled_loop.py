"""The closed loop's scalar laws, each written once, and the offline batch loop over them.

The sensor, the input check, PID, SMC, the command limit, the actuator and the plant step
are plain-float functions (floats and tuples in and out, no Python objects). A single
controller and a single plant call them once a step (``PIDController``, ``SMCController``,
``Sensor.measure_one``, ``actuate``, ``TwoMassPlant.step_one``: the nodes' path), and
numba compiles the very same functions into the offline simulator's batch loop
(``compiled``). The numpy array paths of ``controllers`` and ``plant`` stay as the
fallback where numba is missing and as the oracle the tests hold these laws to.

Why a compiler: a step of the numpy loop is some fifty numpy calls of a few microseconds
each whatever the batch, so a batch of 1,000 cannot reach 1e7 plant steps/s, and a single
run pays the same fifty calls for one element; compiled, a plant step costs tens of
nanoseconds. Each loop runs the steps ``k0`` to ``k1 - 1`` in place on the arrays it is
given; the end rule stays with the caller. Why the laws and the loop share this file:
numba's on-disk cache is renewed when the file of the function it compiled changes, not
when a function it calls from another file does. This module imports no numba (the
nodes never need it); ``compiled`` does, on first use.
"""

from __future__ import annotations

import functools
import math
import types
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

Array = np.ndarray
#: One sample as the laws take it: sane, then r, r', r'', x1, x1' (zeroed if not sane).
Checked = tuple[bool, float, float, float, float, float]

#: No position (m), velocity (m/s) or acceleration (m/s^2) of a sane input is this large.
#: Beyond it an input is a fault: products with gains could overflow and poison the state.
SIGNAL_LIMIT = 1e6


def quantised(value: float, step: float) -> float:
    """``value`` rounded to a multiple of ``step`` where the step is positive (half to even).

    ``round(x, 0)`` is a float in Python and in numba (``round(x)`` would be an integer,
    bounded in numba), so a diverged value stays inf or NaN instead of failing.
    """
    return round(value / step, 0) * step if step > 0.0 else value


def sensed(value: float, std: float, normal: float, step: float) -> float:
    """One channel as the sensor reports it: noise (``std`` times a normal), then quantised."""
    return quantised(value + std * normal, step)


def checked(r0: float, r1: float, r2: float, y0: float, y1: float) -> Checked:
    """Whether every input is finite and within +-SIGNAL_LIMIT, and the inputs, zeroed if not.

    Zeroed, an insane sample cannot overflow a law (NaN compares False: refused too).
    """
    if (
        abs(r0) <= SIGNAL_LIMIT
        and abs(r1) <= SIGNAL_LIMIT
        and abs(r2) <= SIGNAL_LIMIT
        and abs(y0) <= SIGNAL_LIMIT
        and abs(y1) <= SIGNAL_LIMIT
    ):
        return True, r0, r1, r2, y0, y1
    return False, 0.0, 0.0, 0.0, 0.0, 0.0


def sign(value: float) -> int:
    """-1, 0 or 1 as ``value`` is negative, zero or positive (0 for NaN)."""
    return (value > 0.0) - (value < 0.0)


def pid_law(  # noqa: PLR0917
    gains: Sequence[float], on_error: bool, dt: float, started: bool, integral: float,
    derivative: float, sample: Checked,
) -> tuple[float, float, float, bool]:  # fmt: skip
    """One PID step: the command, the integral and derivative it leaves, whether it took them.

    ``gains``: kp, ki, kd, the derivative filter's time constant (s), the integral's bound
    (integral_limit_n / ki) and umax (N); ``on_error``: the derivative acts on the error's
    rate, else on the measured rate; ``started``: the derivative filter has a past. See
    ``PIDController`` for the law. An insane sample, or a state it would make non-finite,
    gives 0 and leaves the integral and the derivative as they were.
    """
    kp, ki, kd, filter_s, bound, umax = gains
    sane, r0, r1, _, y0, y1 = sample
    error = r0 - y0
    rate = r1 - y1 if on_error else -y1
    new_derivative = derivative + dt / (filter_s + dt) * (rate - derivative) if started else rate
    new_integral = min(max(integral + error * dt, -bound), bound)
    trial = kp * error + ki * new_integral + kd * new_derivative
    if abs(trial) > umax and sign(trial) == sign(error):
        new_integral = integral  # conditional integration: hold while winding
    if sane and math.isfinite(new_derivative) and math.isfinite(new_integral):
        command = kp * error + ki * new_integral + kd * new_derivative
        return command, new_integral, new_derivative, True
    return 0.0, integral, derivative, False


def smc_law(gains: Sequence[float], saturating: bool, sample: Checked) -> float:
    """One sliding-mode command (eqs. 9-15, see ``SMCController``); 0 for an insane sample.

    ``gains``: lambda, eta, Phi, then the nominal value and half-width of m1, k1 and b1;
    ``saturating``: the boundary layer's saturation, else the sign.
    """
    lam, eta, phi, m1n, m1h, k1n, k1h, b1n, b1h = gains
    sane, r0, r1, r2, y0, y1 = sample
    err = y0 - r0
    err_rate = y1 - r1
    surface = err_rate + lam * err
    nominal = k1n * y0 + b1n * y1 + m1n * r2 - m1n * lam * err_rate
    bound = k1h * abs(y0) + b1h * abs(y1) + m1h * abs(r2) + m1h * lam * abs(err_rate)
    switch = min(max(surface / phi, -1.0), 1.0) if saturating else sign(surface)
    return nominal - (bound + eta) * switch if sane else 0.0


def limited(command: float, umax: float) -> tuple[float, float, bool]:
    """The controller's limit: ``command`` made finite (else 0), within +-umax, and if at it."""
    finite = command if math.isfinite(command) else 0.0
    return finite, min(max(finite, -umax), umax), abs(finite) >= umax


def actuated(effort: float, limit: float) -> tuple[float, bool]:
    """The actuator's: the effort applied for ``effort`` (within +-limit) and whether it clamped."""
    applied = min(max(effort, -limit), limit)
    return applied, applied != effort


def plant_step(  # noqa: PLR0917
    ad: Sequence[Sequence[float]], bd: Sequence[float], substeps: int, u: float,
    x0: float, x1: float, x2: float, x3: float,
) -> tuple[float, float, float, float]:  # fmt: skip
    """The plant's state one period later: ``substeps`` exact steps x' = Ad x + Bd u.

    The four products are paired as numpy's einsum pairs them in ``TwoMassPlant.step``.
    """
    for _ in range(substeps):
        x0, x1, x2, x3 = (
            ((ad[0][0] * x0 + ad[0][2] * x2) + (ad[0][1] * x1 + ad[0][3] * x3)) + u * bd[0],
            ((ad[1][0] * x0 + ad[1][2] * x2) + (ad[1][1] * x1 + ad[1][3] * x3)) + u * bd[1],
            ((ad[2][0] * x0 + ad[2][2] * x2) + (ad[2][1] * x1 + ad[2][3] * x3)) + u * bd[2],
            ((ad[3][0] * x0 + ad[3][2] * x2) + (ad[3][1] * x1 + ad[3][3] * x3)) + u * bd[3],
        )
    return x0, x1, x2, x3


def deflection(x1: Any, x2: Any) -> Any:
    """|x2 - x1|, the hidden mode's deflection (m); floats or arrays."""
    return abs(x2 - x1)


def deviation(x2: Any, target: float) -> Any:
    """|x2 - target|, the tool's distance to the target (m); floats or arrays."""
    return abs(x2 - target)


def at_limit(effort: Any, umax: float) -> Any:
    """Whether the effort applied is at the limit ``umax`` (a hair of rounding forgiven)."""
    return abs(effort) >= umax * (1.0 - 1e-12)


def settled(v1: float, v2: float, spread: float, tolerance: float) -> bool:
    """``scenario.is_settled`` of one state: |v1|, |v2| and |x2 - x1| below ``tolerance``.

    A NaN is not settled (as the maximum of the three, NaN, is not below it).
    """
    return abs(v1) < tolerance and abs(v2) < tolerance and abs(spread) < tolerance


#: Columns of a running reduction of a run's metrics (``reduced_sample``), one row per
#: run: for the errors of x1 and x2 against the raw and the shaped reference, the largest
#: |error|, a power of two that scales it below 1 and the sum of the scaled squares; the
#: peak effort and command; the samples at the limit; the largest deflection and deviation
#: in the residual window; the samples in it; the samples.
REDUCED_COLUMNS = 19

#: The running reduction of one run, as the columns of REDUCED_COLUMNS.
Reduced = tuple[float, ...]


def folded(largest: float, scale: float, squares: float, value: float) -> Reduced:
    """|value| folded into a running largest and sum of squares scaled by ``scale``.

    The scale is a power of two (exact, no rounding) kept so that every scaled |value| is
    below 1: the squares cannot overflow. NaN stays the largest once seen, as in np.max.
    """
    size = abs(value)
    largest, scale, squares = widened(largest, scale, squares, size)
    term = size * scale
    return largest, scale, squares + term * term


def widened(largest: float, scale: float, squares: float, size: float) -> Reduced:
    """The running largest, scale and scaled squares once a magnitude ``size`` is seen.

    Its own square is not added. A larger ``size`` that the scale would bring to 1 or
    more takes a power of two below it, and the squares are rescaled exactly.
    """
    if size > largest or math.isnan(size):
        largest = size
        if size * scale >= 1.0 and math.isfinite(size):
            wider = math.ldexp(1.0, -math.frexp(size)[1])
            squares *= (wider / scale) ** 2
            scale = wider
    return largest, scale, squares


def largest_of(largest: float, value: float) -> float:
    """The larger of the two, NaN as np.max has it: once seen, it stays."""
    return value if value > largest or math.isnan(value) else largest


def reduced_sample(  # noqa: PLR0917
    acc: Reduced, x1: float, x2: float, u: float, command: float, raw: float, shaped: float,
    umax: float, target: float, windowed: bool,
) -> Reduced:  # fmt: skip
    """``acc`` with one more sample of a run (in its residual window if ``windowed``)."""
    deflected, deviated, inside = acc[15], acc[16], acc[17]
    if windowed:
        deflected = largest_of(deflected, deflection(x1, x2))
        deviated = largest_of(deviated, deviation(x2, target))
        inside += 1.0
    return (
        folded(acc[0], acc[1], acc[2], x1 - raw)
        + folded(acc[3], acc[4], acc[5], x1 - shaped)
        + folded(acc[6], acc[7], acc[8], x2 - raw)
        + folded(acc[9], acc[10], acc[11], x2 - shaped)
        + (largest_of(acc[12], abs(u)), largest_of(acc[13], abs(command)))
        + (acc[14] + (1.0 if at_limit(u, umax) else 0.0), deflected, deviated, inside)
        + (acc[18] + 1.0,)
    )


def reduction_row(reduced: Array, b: int) -> Reduced:
    """Row b of ``reduced`` (runs, REDUCED_COLUMNS) as a running reduction."""
    r = reduced[b]
    return (
        r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11], r[12],
        r[13], r[14], r[15], r[16], r[17], r[18],
    )  # fmt: skip


def store_reduction(reduced: Array, b: int, acc: Reduced) -> None:
    """Row b of ``reduced`` set to the running reduction ``acc``."""
    for j in range(REDUCED_COLUMNS):
        reduced[b, j] = acc[j]


#: A plant's exact step as plain values: Ad's rows and Bd.
PlantStep = tuple[tuple[tuple[float, float, float, float], ...], tuple[float, float, float, float]]


def _plant_of(b: int, ad: Array, bd: Array) -> PlantStep:
    """Element b's exact step (``plant_step``'s ad and bd) as plain values, read once.

    A loop that handed a law a row of an array at each step would have numba count a
    reference to it at each call: an atomic operation on memory all threads share.
    """
    m = ad[b]
    matrix = (
        (m[0, 0], m[0, 1], m[0, 2], m[0, 3]), (m[1, 0], m[1, 1], m[1, 2], m[1, 3]),
        (m[2, 0], m[2, 1], m[2, 2], m[2, 3]), (m[3, 0], m[3, 1], m[3, 2], m[3, 3]),
    )  # fmt: skip
    return matrix, (bd[b, 0], bd[b, 1], bd[b, 2], bd[b, 3])


def _sensor_of(b: int, std: Array, step: Array) -> tuple[float, float, float, float]:
    """Element b's sensor as plain values: the std and step of x1, then of v1."""
    return std[b, 0], step[b, 0], std[b, 1], step[b, 1]


def _sensed_pair(
    x0: float, x1: float, n0: float, n1: float, sensor: tuple[float, float, float, float]
) -> tuple[float, float]:
    """The sensor's reading of x1 and v1 (``sensor``: ``_sensor_of``), given its normals."""
    return sensed(x0, sensor[0], n0, sensor[1]), sensed(x1, sensor[2], n1, sensor[3])


def _sample(  # noqa: PLR0917
    b: int, k: int, k0: int, base: int, row: int, x0: float, x1: float, shaped: Array,
    normals: Array, std: Array, step: Array, measured: Array,
) -> Checked:  # fmt: skip
    """Step k of element b: the sensor's reading (stored at k - base), the law's sample."""
    n0, n1 = normals[b, k - k0, 0], normals[b, k - k0, 1]
    y0, y1 = _sensed_pair(x0, x1, n0, n1, _sensor_of(b, std, step))
    measured[b, k - base, 0], measured[b, k - base, 1] = y0, y1
    return checked(shaped[row, k, 0], shaped[row, k, 1], shaped[row, k, 2], y0, y1)


def _pid_gains(gains: Array, b: int) -> tuple[float, float, float, float, float, float]:
    """Column b of a PID batch's ``gains`` (6, B): ``pid_law``'s gains of element b."""
    return gains[0, b], gains[1, b], gains[2, b], gains[3, b], gains[4, b], gains[5, b]


def _smc_gains(gains: Array, b: int) -> tuple[float, ...]:
    """Column b of an SMC batch's ``gains`` (9, B): ``smc_law``'s gains of element b."""
    return (
        gains[0, b], gains[1, b], gains[2, b], gains[3, b], gains[4, b],
        gains[5, b], gains[6, b], gains[7, b], gains[8, b],
    )  # fmt: skip


def _limited_actuated(command: float, umax: float, cap: float) -> tuple[float, float, bool]:
    """The command made finite, the effort applied (both limits), and whether either clipped."""
    finite, within, reached = limited(command, umax)
    applied, clamped = actuated(within, cap)
    return finite, applied, reached or clamped


def _applied(  # noqa: PLR0917
    b: int, i: int, command: float, umax: float, cap: float, commands: Array, effort: Array,
    saturated: Array,
) -> float:  # fmt: skip
    """Element b: the command limited and actuated (stored at i); the effort applied."""
    finite, applied, clipped = _limited_actuated(command, umax, cap)
    commands[b, i], effort[b, i], saturated[b, i] = finite, applied, clipped
    return applied


def _pid_element(  # noqa: PLR0917
    b: int, k_from: int, k_to: int, k0: int, base: int, started: bool, shaped: Array,
    rows: Array, normals: Array, std: Array, step: Array, ad: Array, bd: Array,
    substeps: int, limit: Array, gains: Array, on_error: bool, dt: float, integral: Array,
    derivative: Array, state: Array, states: Array, measured: Array, effort: Array,
    commands: Array, saturated: Array,
) -> bool:  # fmt: skip
    """Steps k_from..k_to-1 of element b, in local variables; whether it took a sample."""
    law = _pid_gains(gains, b)
    a, v, row, cap = ad[b], bd[b], rows[b], limit[b]
    x0, x1, x2, x3 = state[b, 0], state[b, 1], state[b, 2], state[b, 3]
    held_integral, held_derivative = integral[b], derivative[b]
    kept = False
    for k in range(k_from, k_to):
        i = k - base
        states[b, i, 0], states[b, i, 1], states[b, i, 2], states[b, i, 3] = x0, x1, x2, x3
        sample = _sample(b, k, k0, base, row, x0, x1, shaped, normals, std, step, measured)
        command, held_integral, held_derivative, took = pid_law(
            law, on_error, dt, started, held_integral, held_derivative, sample
        )
        kept |= took
        u = _applied(b, i, command, law[5], cap, commands, effort, saturated)
        x0, x1, x2, x3 = plant_step(a, v, substeps, u, x0, x1, x2, x3)
    state[b, 0], state[b, 1], state[b, 2], state[b, 3] = x0, x1, x2, x3
    integral[b], derivative[b] = held_integral, held_derivative
    return kept


#: The loops' range over the batch: ``numba.prange`` once compiled (the elements are
#: spread over the cores: each one's arithmetic is its own and in order, so the numbers do
#: not depend on the threads), Python's range here.
prange = range


def pid_steps(  # noqa: PLR0917
    k0: int, k1: int, base: int, shaped: Array, rows: Array, normals: Array, std: Array,
    step: Array, ad: Array, bd: Array, substeps: int, limit: Array,
    gains: Array, on_error: bool, dt: float, integral: Array, derivative: Array, started: Array,
    state: Array, states: Array, measured: Array, effort: Array, commands: Array,
    saturated: Array,
) -> None:  # fmt: skip
    """Steps k0..k1-1 of a PID batch; ``gains`` (6, B): the rows of ``pid_law``'s gains.

    Element b follows the shaped reference ``shaped[rows[b]]``; ``integral``,
    ``derivative`` (B,) and ``started`` (1,) are the controller's state, ``state`` (B, 4)
    the plant's; ``normals`` (B, k1 - k0, 2) the sensors' draws; step k is stored at
    ``k - base`` of the outputs. The batch shares one ``started`` (the first sample taken
    by any element starts the derivative filter of all, as in PIDController): steps run
    across the batch until it is set, then element by element, each over the whole chunk.
    """
    batch = state.shape[0]
    k = k0
    while k < k1 and not started[0]:
        kept = False
        for b in range(batch):
            kept |= _pid_element(
                b, k, k + 1, k0, base, False, shaped, rows, normals, std, step, ad, bd,
                substeps, limit, gains, on_error, dt, integral, derivative,
                state, states, measured, effort, commands, saturated,
            )  # fmt: skip
        started[0] = kept
        k += 1
    for b in prange(batch):
        _pid_element(
            b, k, k1, k0, base, True, shaped, rows, normals, std, step, ad, bd, substeps,
            limit, gains, on_error, dt, integral, derivative,
            state, states, measured, effort, commands, saturated,
        )  # fmt: skip


def smc_steps(  # noqa: PLR0917
    k0: int, k1: int, base: int, shaped: Array, rows: Array, normals: Array, std: Array,
    step: Array, ad: Array, bd: Array, substeps: int, limit: Array,
    gains: Array, umax: Array, saturating: bool,
    state: Array, states: Array, measured: Array, effort: Array, commands: Array,
    saturated: Array,
) -> None:  # fmt: skip
    """Steps k0..k1-1 of an SMC batch; ``gains`` (9, B): the rows of ``smc_law``'s gains.

    ``umax`` (B,): the controllers' limits; ``saturating``: the boundary-layer saturation
    (else the sign); step k is stored at ``k - base``. The elements are independent: each
    runs the whole chunk, in local variables.
    """
    for b in prange(state.shape[0]):
        law = _smc_gains(gains, b)
        a, v, row, cap = ad[b], bd[b], rows[b], limit[b]
        x0, x1, x2, x3 = state[b, 0], state[b, 1], state[b, 2], state[b, 3]
        for k in range(k0, k1):
            i = k - base
            states[b, i, 0], states[b, i, 1], states[b, i, 2], states[b, i, 3] = x0, x1, x2, x3
            sample = _sample(b, k, k0, base, row, x0, x1, shaped, normals, std, step, measured)
            command = smc_law(law, saturating, sample)
            u = _applied(b, i, command, umax[b], cap, commands, effort, saturated)
            x0, x1, x2, x3 = plant_step(a, v, substeps, u, x0, x1, x2, x3)
        state[b, 0], state[b, 1], state[b, 2], state[b, 3] = x0, x1, x2, x3


#: A run's constants as its reduced loop takes them, read once (see ``_run_constants``).
RunConstants = tuple[
    tuple[tuple[float, float, float, float], ...], tuple[float, float, float, float],
    tuple[float, float, float, float], int, int, float, bool, int, int, int, float, float,
]  # fmt: skip


def _run_constants(  # noqa: PLR0917
    b: int, rows: Array, noisy: Array, std: Array, step: Array, ad: Array, bd: Array,
    limit: Array, bounds: Array, levels: Array,
) -> RunConstants:  # fmt: skip
    """Run b's constants as plain values, read once before its loop.

    Its plant step (``_plant_of``), sensor (``_sensor_of``), reference row, normals' row,
    actuator limit, least steps, whether it then runs until settled, its residual window's
    steps, its target and limit.
    """
    matrix, vector = _plant_of(b, ad, bd)
    return (
        matrix, vector, _sensor_of(b, std, step), rows[b], noisy[b],
        limit[b], bool(bounds[b, 1]), bounds[b, 0], bounds[b, 2], bounds[b, 3], levels[b, 0],
        levels[b, 1],
    )  # fmt: skip


def _reduced_sample_of(  # noqa: PLR0917
    acc: Reduced, k: int, x: tuple[float, float, float, float], command: float, u: float,
    raw: float, shaped: float, run: RunConstants,
) -> Reduced:  # fmt: skip
    """Step k of a run folded into its reduction (``reduced_sample``, its window's steps)."""
    windowed = run[8] <= k < run[9]
    return reduced_sample(acc, x[0], x[2], u, command, raw, shaped, run[11], run[10], windowed)


def _pid_reduced(  # noqa: PLR0917
    b: int, k0: int, k1: int, shaped: Array, reference: Array, rows: Array, normals: Array,
    noisy: Array, std: Array, step: Array, ad: Array, bd: Array, substeps: int, limit: Array,
    gains: Array, on_error: bool, dt: float, integral: Array, derivative: Array,
    started: Array, state: Array, tolerance: float, bounds: Array, levels: Array,
    ends: Array, reduced: Array,
) -> None:  # fmt: skip
    """Steps k0..k1-1 of PID run b, reduced as they run, to its end (``ends[b]``, updated).

    The loop reads the arrays by index only and hands the laws plain values.
    """
    law = _pid_gains(gains, b)
    run = _run_constants(b, rows, noisy, std, step, ad, bd, limit, bounds, levels)
    a, v, sensor, row, j, until, low = run[0], run[1], run[2], run[3], run[4], run[6], run[7]
    x = (state[b, 0], state[b, 1], state[b, 2], state[b, 3])
    held_integral, held_derivative, began = integral[b], derivative[b], started[b]
    acc = reduction_row(reduced, b)
    for k in range(k0, min(k1, ends[b])):
        if until and k >= low and settled(x[1], x[3], x[2] - x[0], tolerance):
            ends[b] = k
            break
        n0 = normals[j, k - k0, 0] if j >= 0 else 0.0
        n1 = normals[j, k - k0, 1] if j >= 0 else 0.0
        r0, r1, r2 = shaped[row, k, 0], shaped[row, k, 1], shaped[row, k, 2]
        y0, y1 = _sensed_pair(x[0], x[1], n0, n1, sensor)
        sample = checked(r0, r1, r2, y0, y1)
        command, held_integral, held_derivative, took = pid_law(
            law, on_error, dt, began, held_integral, held_derivative, sample
        )
        began = began or took
        finite, u, _ = _limited_actuated(command, law[5], run[5])
        acc = _reduced_sample_of(acc, k, x, finite, u, reference[row, k, 0], r0, run)
        x = plant_step(a, v, substeps, u, x[0], x[1], x[2], x[3])
    state[b, 0], state[b, 1], state[b, 2], state[b, 3] = x
    integral[b], derivative[b], started[b] = held_integral, held_derivative, began
    store_reduction(reduced, b, acc)


def _smc_reduced(  # noqa: PLR0917
    b: int, k0: int, k1: int, shaped: Array, reference: Array, rows: Array, normals: Array,
    noisy: Array, std: Array, step: Array, ad: Array, bd: Array, substeps: int, limit: Array,
    gains: Array, umax: Array, saturating: bool, state: Array, tolerance: float,
    bounds: Array, levels: Array, ends: Array, reduced: Array,
) -> None:  # fmt: skip
    """Steps k0..k1-1 of SMC run b, reduced as they run: see ``_pid_reduced``."""
    law = _smc_gains(gains, b)
    run = _run_constants(b, rows, noisy, std, step, ad, bd, limit, bounds, levels)
    a, v, sensor, row, j, until, low = run[0], run[1], run[2], run[3], run[4], run[6], run[7]
    x = (state[b, 0], state[b, 1], state[b, 2], state[b, 3])
    command_limit = umax[b]
    acc = reduction_row(reduced, b)
    for k in range(k0, min(k1, ends[b])):
        if until and k >= low and settled(x[1], x[3], x[2] - x[0], tolerance):
            ends[b] = k
            break
        n0 = normals[j, k - k0, 0] if j >= 0 else 0.0
        n1 = normals[j, k - k0, 1] if j >= 0 else 0.0
        r0, r1, r2 = shaped[row, k, 0], shaped[row, k, 1], shaped[row, k, 2]
        y0, y1 = _sensed_pair(x[0], x[1], n0, n1, sensor)
        sample = checked(r0, r1, r2, y0, y1)
        command = smc_law(law, saturating, sample)
        finite, u, _ = _limited_actuated(command, command_limit, run[5])
        acc = _reduced_sample_of(acc, k, x, finite, u, reference[row, k, 0], r0, run)
        x = plant_step(a, v, substeps, u, x[0], x[1], x[2], x[3])
    state[b, 0], state[b, 1], state[b, 2], state[b, 3] = x
    store_reduction(reduced, b, acc)


def pid_reduced_steps(  # noqa: PLR0917
    k0: int, k1: int, shaped: Array, reference: Array, rows: Array, normals: Array,
    noisy: Array, std: Array, step: Array, ad: Array, bd: Array, substeps: int, limit: Array,
    gains: Array, on_error: bool, dt: float, integral: Array, derivative: Array,
    started: Array, state: Array, tolerance: float, bounds: Array, levels: Array,
    ends: Array, reduced: Array,
) -> None:  # fmt: skip
    """Steps k0..k1-1 of a PID batch, each run's metrics reduced as it runs (no trace).

    As ``pid_steps``, but each run on its own (``started`` (B,): its own filter's past, as
    run alone) and to its own end: ``bounds`` (B, 4) its least steps, whether it then runs
    until settled (``tolerance``), and its residual window's first and past step;
    ``levels`` (B, 2) its target and limit; ``ends`` (B,) its last step, lowered where it
    settles; ``reduced`` (B, REDUCED_COLUMNS) its running reduction. ``reference`` and
    ``shaped`` (R, n, 3): the raw and shaped references; ``normals`` (S, k1 - k0, 2) the
    draws of the noisy sensors, run b's at row ``noisy[b]`` (-1: quiet).
    """
    for b in prange(state.shape[0]):
        _pid_reduced(
            b, k0, k1, shaped, reference, rows, normals, noisy, std, step, ad, bd, substeps,
            limit, gains, on_error, dt, integral, derivative, started, state, tolerance,
            bounds, levels, ends, reduced,
        )  # fmt: skip


def smc_reduced_steps(  # noqa: PLR0917
    k0: int, k1: int, shaped: Array, reference: Array, rows: Array, normals: Array,
    noisy: Array, std: Array, step: Array, ad: Array, bd: Array, substeps: int, limit: Array,
    gains: Array, umax: Array, saturating: bool, state: Array, tolerance: float,
    bounds: Array, levels: Array, ends: Array, reduced: Array,
) -> None:  # fmt: skip
    """Steps k0..k1-1 of an SMC batch reduced as it runs: see ``pid_reduced_steps``."""
    for b in prange(state.shape[0]):
        _smc_reduced(
            b, k0, k1, shaped, reference, rows, normals, noisy, std, step, ad, bd, substeps,
            limit, gains, umax, saturating, state, tolerance, bounds, levels, ends, reduced,
        )  # fmt: skip


#: What numba compiles into the loops' code (inline, as one function: no call per step).
_INLINED = (
    quantised, sensed, checked, sign, pid_law, smc_law, limited, actuated, plant_step,
    deflection, deviation, at_limit, settled, widened, folded, largest_of, reduced_sample,
    reduction_row, store_reduction, _plant_of, _sensor_of, _sensed_pair, _sample, _pid_gains,
    _smc_gains, _limited_actuated, _applied, _run_constants, _reduced_sample_of,
)  # fmt: skip
#: The functions over one element, compiled once each (the loops call them per element).
_ELEMENTS = (_pid_element, _pid_reduced, _smc_reduced)


@functools.cache
def compiled(
    parallel: bool = True, *, reduced: bool = False
) -> tuple[Callable[..., None], Callable[..., None]]:
    """``pid_steps`` and ``smc_steps`` compiled by numba: once per process, cached on disk.

    numba compiles the very functions above, each looking up the others among the compiled
    ones (the module's own names stay plain Python for the nodes); no fastmath, so every
    operation rounds as in Python. ``parallel``: the loops over the batch run on numba's
    threads (``NUMBA_NUM_THREADS``, ``numba.set_num_threads``); else on the caller's
    thread, without the GIL. ``reduced``: ``pid_reduced_steps`` and ``smc_reduced_steps``
    instead. The cache sits next to this file (or in numba's user cache) and is renewed
    when this file changes.
    """
    import numba  # noqa: PLC0415 (seconds to import: only the batch loop needs it)

    names = {**globals(), "prange": numba.prange if parallel else range}
    for law in _INLINED:
        names[law.__name__] = numba.njit(inline="always")(_rebound(law, names))
    for element in _ELEMENTS:
        names[element.__name__] = numba.njit(nogil=True)(_rebound(element, names))
    compile_loop = numba.njit(cache=True, **({"parallel": True} if parallel else {"nogil": True}))
    variant = "" if parallel else "_serial"  # its own name: its own entry in the cache
    loops = (pid_reduced_steps, smc_reduced_steps) if reduced else (pid_steps, smc_steps)
    pid, smc = (compile_loop(_rebound(loop, names, variant)) for loop in loops)
    return pid, smc


def _rebound(
    function: Callable[..., object], names: dict[str, object], variant: str = ""
) -> Callable[..., object]:
    """``function`` looking up its global names in ``names`` (its name with ``variant``)."""
    rebound = types.FunctionType(function.__code__, names, function.__name__ + variant)
    rebound.__qualname__ = function.__qualname__ + variant
    return rebound
