"""Property-based tests of the core (issue 8 §5), over the valid ranges the code declares.

The ranges come from their one source: the parameter table (``core/parameters.py``) for
node parameters, the shaper registry (``core/shapers.py``) for each shaper's damping,
tolerance and order. Hypothesis draws inputs there (and hostile values where the code
promises to withstand anything); each test is bounded to a few seconds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from shaped_control.core.controllers import (
    Bounds,
    DerivativeOn,
    PIDController,
    PIDGains,
    SMCController,
    SMCParams,
    Switching,
)
from shaped_control.core.discrete import StreamingShaper, discretize, shape_signal
from shaped_control.core.errors import ConfigError
from shaped_control.core.metrics import RunSignals, compute_metrics
from shaped_control.core.parameters import node_parameters
from shaped_control.core.plant import TwoMassParams, TwoMassPlant
from shaped_control.core.shapers import SHAPERS, Interval, design_shaper, residual_vibration
from shaped_control.core.trajectory import RampWaitReturn

#: Bounded runtime: no per-example deadline (the machine is shared), few examples.
FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
#: numpy warns on the overflows that hostile or extreme inputs cause; the tests check results.
overflows = pytest.mark.filterwarnings("ignore::RuntimeWarning")


def table(node: str, name: str, *, low: float | None = None, high: float | None = None):
    """Floats valid for the parameter ``node.name`` of the table (optionally narrowed)."""
    spec = next(s for s in node_parameters(node) if s.name == name)
    lowest = spec.low if low is None else max(low, spec.low)
    highest = spec.high if high is None else min(high, spec.high)
    return st.floats(lowest, highest, exclude_min=spec.low_open and lowest == spec.low)


def within(interval: Interval, *, high: float | None = None):
    """Floats inside a registry interval (optionally capped)."""
    top = interval.high if high is None else min(high, interval.high)
    return st.floats(
        interval.low,
        top,
        exclude_min=interval.low_open,
        exclude_max=interval.high_open and top == interval.high,
    )


# -- shapers ------------------------------------------------------------------------------

#: The table's bound on zeta (the registry's widest row is open at 1).
ZETA_HIGH = next(s.high for s in node_parameters("shaper") if s.name == "zeta")
#: Lowest natural frequency drawn for the invariants: a damped period of 6283 s, longer
#: than any run; below it see test_tiny_wn_is_designed_or_refused_by_name.
WN_FLOOR = 1e-3


#: The (zeta, tolerance) of the SI designs drawn: the ends and the middle of their ranges.
SI_POINTS = st.sampled_from([(z, v) for z in (0.0, 0.05, 0.5) for v in (0.001, 0.05, 0.2)])


@st.composite
def designs(draw: st.DrawFn) -> tuple[str, float, float, float, int | None]:
    """(name, wn, zeta, tolerance, order): a valid input of design_shaper for any row."""
    name = draw(st.sampled_from(sorted(SHAPERS)))
    spec = SHAPERS[name]
    wn = draw(table("shaper", "wn_rad_s", low=WN_FLOOR))
    zeta = draw(within(spec.zeta_range, high=ZETA_HIGH))
    tolerance = draw(within(spec.tolerance_range)) if spec.tolerance_range else 0.05
    if spec.uses_band:  # an SI design is a linear programme (~0.5 s): a few, cached
        zeta, tolerance = draw(SI_POINTS)
    order = None
    if spec.order_range:
        order = draw(st.integers(int(spec.order_range.low), int(spec.order_range.high)))
    return name, wn, zeta, tolerance, order


@FAST
@given(designs())
def test_every_design_has_unit_gain_and_sorted_times_from_zero(design):
    name, wn, zeta, tolerance, order = design
    shaper = design_shaper(name, wn, zeta, tolerance=tolerance, order=order)
    amplitudes, times = np.array(shaper.amplitudes), np.array(shaper.times_s)
    assert math.fsum(shaper.amplitudes) == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.isfinite(amplitudes)) and np.all(np.isfinite(times))
    assert times[0] == 0.0
    assert np.all(np.diff(times) > 0.0)
    assert np.all(amplitudes >= 0.0)
    level = residual_vibration(amplitudes, times, wn, zeta)
    assert SHAPERS[name].design_residual.holds(float(level), tolerance), level


@FAST
@given(designs())
@example(("zvdn", 10.0, 0.999, 0.05, 20))
def test_every_design_has_positive_amplitudes(design):
    name, wn, zeta, tolerance, order = design
    shaper = design_shaper(name, wn, zeta, tolerance=tolerance, order=order)
    assert min(shaper.amplitudes) > 0.0, shaper.amplitudes


@overflows
@FAST
@given(st.sampled_from(sorted(SHAPERS)), st.floats(5e-324, 1e-300))
@example("zv", 5e-324)
def test_tiny_wn_is_designed_or_refused_by_name(name, wn):
    try:
        shaper = design_shaper(name, wn, 0.0, order=2)
    except ConfigError as error:
        assert "wn_rad_s" in str(error), str(error)
    else:
        assert np.all(np.isfinite(shaper.times_s))


# -- the streaming shaper -----------------------------------------------------------------


@st.composite
def discrete_shapers(draw: st.DrawFn):
    """A registry shaper realised at a sample period, with at most ~2,000 samples of history."""
    name = draw(st.sampled_from(sorted(SHAPERS)))
    spec = SHAPERS[name]
    dt = draw(table("plant", "control_period_s", low=1e-4, high=1e-2))
    samples_per_period = draw(st.floats(2.5, 200.0))
    zeta = draw(within(spec.zeta_range, high=min(ZETA_HIGH, 0.9)))
    tolerance = draw(within(spec.tolerance_range)) if spec.tolerance_range else 0.05
    if spec.uses_band:
        zeta, tolerance = draw(SI_POINTS)
    wn = 2.0 * math.pi / (samples_per_period * dt) / math.sqrt(1.0 - zeta**2)
    order = draw(st.integers(0, 6)) if spec.order_range else None
    return discretize(design_shaper(name, wn, zeta, tolerance=tolerance, order=order), dt)


@FAST
@given(
    discrete_shapers(),
    st.integers(1, 3),
    st.integers(1, 600),
    st.floats(1e-3, 1e6),
    st.integers(0, 2**32 - 1),
)
def test_streaming_shaper_equals_the_offline_convolution(shaper, channels, length, scale, seed):
    rng = np.random.default_rng(seed)
    signal = scale * np.cumsum(rng.standard_normal((length, channels)), axis=0)
    stream = StreamingShaper(shaper, channels)
    streamed = np.array([stream.step(sample) for sample in signal])
    offline = shape_signal(shaper, signal)
    np.testing.assert_allclose(streamed, offline, rtol=0, atol=1e-12 * np.max(np.abs(signal)))


# -- controllers ----------------------------------------------------------------------------

#: What a broken sensor or a bad message may deliver: non-finite and near-overflow values.
HOSTILE = (math.nan, math.inf, -math.inf, 1.7e308, -1.7e308)
any_float = st.one_of(st.floats(), st.sampled_from(HOSTILE))
sane_float = st.floats(-1e3, 1e3)
periods = table("controller", "control_period_s")


def pid_gains(derivative_on: DerivativeOn | None = None):
    """PIDGains valid by the table (``derivative_on`` fixed for a batch)."""
    return st.builds(
        PIDGains,
        kp=table("controller", "kp"),
        ki=table("controller", "ki"),
        kd=table("controller", "kd"),
        derivative_on=st.just(derivative_on) if derivative_on else st.sampled_from(DerivativeOn),
        derivative_filter_s=table("controller", "derivative_filter_s"),
        integral_limit_n=table("controller", "integral_limit_n"),
        umax_n=table("controller", "umax_n"),
    )


def bounds(name: str):
    """Ordered (low, high) bounds of a Table II parameter, valid by the table."""
    values = table("controller", name)
    return st.tuples(values, values).map(lambda pair: Bounds(*sorted(pair)))


def smc_shared():
    """The non-numeric SMC fields, one value for a whole batch."""
    return st.fixed_dictionaries(
        {
            "switching": st.sampled_from(Switching),
            "m1_kg": bounds("smc_m1_bounds_kg"),
            "k1_n_m": bounds("smc_k1_bounds_n_m"),
            "b1_n_s_m": bounds("smc_b1_bounds_n_s_m"),
        }
    )


def smc_params(shared: dict):
    """SMCParams valid by the table, with the ``shared`` non-numeric fields."""
    return st.builds(
        SMCParams,
        smc_lambda=table("controller", "smc_lambda"),
        eta=table("controller", "smc_eta"),
        boundary_layer=table("controller", "smc_boundary_layer"),
        umax_n=table("controller", "umax_n"),
        **{key: st.just(value) for key, value in shared.items()},
    )


@st.composite
def controllers(draw: st.DrawFn, batch: int | None = None):
    """A fresh PID or SMC controller (a batch of ``batch`` configs if given) and a factory."""
    dt = draw(periods)
    if draw(st.booleans()):
        on = draw(st.sampled_from(DerivativeOn))
        kind, configs = PIDController, st.lists(pid_gains(on), min_size=batch, max_size=batch)
        config = draw(configs) if batch else draw(pid_gains())
    else:
        shared = draw(smc_shared())
        kind = SMCController
        many = st.lists(smc_params(shared), min_size=batch, max_size=batch)
        config = draw(many) if batch else draw(smc_params(shared))
    return lambda: kind(config, dt)


def samples(values, batch: int | None = None):
    """(reference (..,3), measured (..,2), dt_s or None) drawn from ``values``."""
    shape = () if batch is None else (batch,)
    arrays = [
        st.lists(values, min_size=n * (batch or 1), max_size=n * (batch or 1)).map(
            lambda items, n=n: np.array(items, dtype=float).reshape((*shape, n))
        )
        for n in (3, 2)
    ]
    return st.tuples(*arrays, st.one_of(st.none(), table("controller", "timeout_s")))


def _assert_bounded(controller, reference, measured, dt_s) -> np.ndarray:
    effort = np.asarray(controller.step(reference, measured, dt_s))
    assert np.all(np.isfinite(effort)), (reference, measured, effort)
    assert np.all(np.abs(effort) <= controller.umax_n), (reference, measured, effort)
    return effort


@overflows
@FAST
@given(controllers(), st.lists(samples(any_float), min_size=1, max_size=20))
def test_effort_is_finite_and_within_umax_for_any_input(make, inputs):
    controller = make()
    for reference, measured, dt_s in inputs:
        _assert_bounded(controller, reference, measured, dt_s)


@overflows
@FAST
@given(
    st.integers(1, 4).flatmap(
        lambda b: st.tuples(
            controllers(b), st.lists(samples(any_float, b), min_size=1, max_size=10)
        )
    )
)
def test_batch_effort_is_finite_and_within_umax_for_any_input(case):
    make, inputs = case
    controller = make()
    for reference, measured, dt_s in inputs:
        assert _assert_bounded(controller, reference, measured, dt_s).shape == reference.shape[:1]


@st.composite
def hostile_samples(draw: st.DrawFn):
    """A sample in which at least one field is hostile (the rest anything)."""
    reference, measured, dt_s = draw(samples(any_float))
    flat = np.concatenate((reference, measured))
    flat[draw(st.integers(0, 4))] = draw(st.sampled_from(HOSTILE))
    return flat[:3], flat[3:], dt_s


@overflows
@FAST
@given(
    controllers(),
    st.lists(samples(sane_float), max_size=5),
    hostile_samples(),
    st.lists(samples(sane_float), min_size=1, max_size=5),
)
@example(
    lambda: PIDController(PIDGains(), 0.001),
    [(np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0]), None)],
    (np.array([0.0, 0.0, 0.0]), np.array([0.0, math.nan]), None),
    [(np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.0]), None)],
)
def test_a_hostile_input_leaves_no_trace(make, before, hostile, after):
    """A hostile sample is rejected without a trace, as the nodes drop a bad message.

    After it, sane inputs get what a fresh controller given the same sane inputs (and not
    the hostile one) gives.
    """
    hit, fresh = make(), make()
    for reference, measured, dt_s in before:
        hit.step(reference, measured, dt_s)
        fresh.step(reference, measured, dt_s)
    _assert_bounded(hit, *hostile)
    for reference, measured, dt_s in after:
        expected = fresh.step(reference, measured, dt_s)
        got = _assert_bounded(hit, reference, measured, dt_s)
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * float(hit.umax_n))


# -- the plant ------------------------------------------------------------------------------


def energy(params: TwoMassParams, state: np.ndarray) -> float:
    """Kinetic plus spring energy (J) of a state [x1, v1, x2, v2]."""
    x1, v1, x2, v2 = state
    return 0.5 * (
        params.m1_kg * v1**2
        + params.m2_kg * v2**2
        + params.k1_n_m * x1**2
        + params.k2_n_m * (x2 - x1) ** 2
    )


PLANT_NAMES = ("m1_kg", "m2_kg", "k1_n_m", "k2_n_m", "b1_n_s_m", "b2_n_s_m")
plant_params = st.builds(TwoMassParams, **{name: table("plant", name) for name in PLANT_NAMES})
#: Masses from 1 mg for the energy property (1/m must not overflow): see test_stiff_plant_...
MASS_FLOOR_KG = 1e-6
scaled_plant_params = st.builds(
    TwoMassParams,
    **{
        name: table("plant", name, low=MASS_FLOOR_KG if name.startswith("m") else None)
        for name in PLANT_NAMES
    },
)
#: Largest rate (1/s) times sub-step (s) drawn for the energy property: up to here the
#: matrix exponential is accurate to round-off; beyond, see test_stiff_plant_...
STIFFNESS_LIMIT = 1e4


def stiffness(params: TwoMassParams, step_s: float) -> float:
    """The fastest rate of the plant (1/s: sqrt(k/m) or b/m) times the sub-step (s)."""
    m1, m2, k1, k2 = params.m1_kg, params.m2_kg, params.k1_n_m, params.k2_n_m
    b1, b2 = params.b1_n_s_m, params.b2_n_s_m
    rates = (math.sqrt((k1 + k2) / m1), math.sqrt(k2 / m2), (b1 + b2) / m1, b2 / m2)
    return max(rates) * step_s


@FAST
@given(
    scaled_plant_params,
    table("plant", "control_period_s"),
    st.integers(1, 20),
    st.lists(st.floats(-100.0, 100.0), min_size=4, max_size=4),
)
def test_energy_never_grows_without_input(params, dt, substeps, start):
    assume(stiffness(params, dt / substeps) <= STIFFNESS_LIMIT)
    plant = TwoMassPlant(params, dt, substeps)
    state = np.array(start)
    level = initial = energy(params, state)
    # the energy of a state error of 1e-10 of the start: the round-off floor once decayed
    # (hypothesis found 6e-23 J from a start of zero energy with a damping of 3e4 N s/m)
    scale = params.m1_kg + params.m2_kg + params.k1_n_m + params.k2_n_m
    floor = 1e-12 * initial + 1e-20 * scale * float(np.max(np.abs(state))) ** 2
    for _ in range(50):
        state = plant.step(state, 0.0)
        now = energy(params, state)
        assert now <= level * (1.0 + 1e-9) + floor, (initial, level, now)
        level = now


@overflows
@FAST
@given(plant_params, table("plant", "control_period_s"), st.integers(1, 20))
@example(TwoMassParams(m1_kg=1.0, m2_kg=1e-70, k1_n_m=0.0, k2_n_m=1.0), 1.0, 5)
@example(TwoMassParams(m1_kg=5e-324, m2_kg=1.0, k1_n_m=0.0, k2_n_m=1.0), 1.0, 1)
def test_stiff_plant_is_refused_or_stays_finite(params, dt, substeps):
    try:
        plant = TwoMassPlant(params, dt, substeps)
    except ConfigError:
        return
    state = plant.initial_state(0.0)
    for _ in range(10):
        state = plant.step(state, 1.0)
    assert np.all(np.isfinite(state)), state


# -- trajectory and metrics -----------------------------------------------------------------


#: Shortest ramp drawn (s): one control period; see test_tiny_ramps_... below it.
RAMP_FLOOR_S = 1e-3


@st.composite
def trajectories(draw: st.DrawFn, ramp_floor_s: float = RAMP_FLOOR_S) -> RampWaitReturn:
    """A ramp-wait-return valid by the table, with a blend where it fits."""
    values = {
        name: draw(
            table(
                "trajectory", name, low=ramp_floor_s if "ramp" in name or "return" in name else None
            )
        )
        for name in ("amplitude_m", "start_m", "start_delay_s", "ramp_s", "wait_s", "return_s")
    }
    values["hold_s"] = draw(table("trajectory", "hold_s"))
    room = min(values["ramp_s"], values["return_s"], values["wait_s"], 2 * values["start_delay_s"])
    blend_floor = ramp_floor_s * 1e-3  # a shorter blend: an acceleration near overflow
    blends = st.just(0.0)
    if room >= blend_floor:
        blends = st.sampled_from([0.0, room]) | st.floats(blend_floor, room)
    values["blend_s"] = draw(blends)
    return RampWaitReturn(**values)


def sample_times(trajectory: RampWaitReturn):
    """Times before, inside and after the cycle, and the corners themselves."""
    end = trajectory.duration_s
    inside = st.lists(st.floats(-1.0, end + 1.0), min_size=1, max_size=50)
    return inside.map(lambda times: np.array([*times, *trajectory.corners_s, 0.0, end]))


def _position_errors(trajectory: RampWaitReturn, times: np.ndarray) -> tuple[float, float]:
    """How far the sampled positions (vector and scalar paths) leave [start, target] (m)."""
    low, high = sorted((trajectory.start_m, trajectory.target_m))
    vector = trajectory.sample(times)
    scalar = np.array([trajectory.sample(float(t)) for t in times])
    for samples in (vector, scalar):
        assert np.all(np.isfinite(samples)), samples
    positions = np.concatenate((vector[:, 0], scalar[:, 0]))
    return float(low - positions.min()), float(positions.max() - high)


@FAST
@given(trajectories().flatmap(lambda tr: st.tuples(st.just(tr), sample_times(tr))))
def test_trajectory_is_finite_and_stays_between_start_and_target(case):
    trajectory, times = case
    # the position sums four ramps dv * (t - corner): allow their round-off
    speed = abs(trajectory.amplitude_m) * (1 / trajectory.ramp_s + 1 / trajectory.return_s)
    slack = 8 * np.finfo(float).eps * (abs(trajectory.start_m) + speed * np.max(np.abs(times)))
    below, above = _position_errors(trajectory, times)
    assert below <= slack and above <= slack, (below, above, slack)


#: Found by hypothesis: a 1 ms ramp out of 45.6 m, back in 497 s, an hour of hold.
DRIFTING = RampWaitReturn(
    45.625, ramp_s=0.001, wait_s=0.0, return_s=497.0, start_delay_s=1.7095557953430216,
    hold_s=3599.408866669119,
)  # fmt: skip


@FAST
@given(trajectories().flatmap(lambda tr: st.tuples(st.just(tr), sample_times(tr))))
@example((DRIFTING, np.array([DRIFTING.duration_s])))  # -5.96e-8 m at the end, 4098 s
def test_trajectory_stays_within_the_analysis_tolerance(case):
    trajectory, times = case
    slack = 1e-9 * max(abs(trajectory.amplitude_m), 1e-12)  # as metrics.wait_window
    below, above = _position_errors(trajectory, times)
    assert below <= slack and above <= slack, (below, above, slack)


@overflows
@FAST
@given(
    st.floats(0.0, 1e-3),
    st.floats(0.0, 1e-3),
    st.floats(0.0, 1e-6),
    st.lists(st.floats(-1.0, 10.0), min_size=1, max_size=20),
)
@example(5e-324, 1.0, 0.0, [0.0, 0.5, 0.6, 10.0])
@example(1.0, 1.0, 5e-324, [0.5, 1.5])
def test_tiny_ramps_are_refused_by_name_or_stay_finite(ramp_s, return_s, blend_s, times):
    try:
        trajectory = RampWaitReturn(
            1.0, ramp_s=ramp_s, return_s=return_s, wait_s=1.0, blend_s=blend_s
        )
    except ConfigError as error:
        assert any(name in str(error) for name in ("ramp_s", "return_s", "blend_s")), error
        return
    assert np.all(np.isfinite(trajectory.sample(np.array(times))))


@st.composite
def run_signals(draw: st.DrawFn, deviation) -> tuple[RunSignals, float]:
    """Signals of a run (the references real, masses and effort anything ``deviation`` draws).

    The shaper finishes within the wait and the residual window opens inside it.
    """
    dt = 0.01
    wait = draw(st.floats(0.5, 5.0))
    trajectory = RampWaitReturn(
        draw(st.floats(0.01, 100.0) | st.floats(-100.0, -0.01)),
        ramp_s=draw(st.floats(0.05, 2.0)),
        wait_s=wait,
        return_s=draw(st.floats(0.05, 2.0)),
        start_delay_s=draw(st.floats(0.0, 1.0)),
        hold_s=draw(st.floats(0.0, 2.0)),
        start_m=draw(st.floats(-100.0, 100.0)),
    )
    t = np.arange(int(trajectory.duration_s / dt) + 2) * dt
    raw = trajectory.sample(t)
    duration = draw(st.floats(0.05, 0.25)) * wait  # the shaper's, a ZV's half period
    shaper = discretize(design_shaper("zv", math.pi / duration, 0.0), dt)
    shaped = shape_signal(shaper, raw)[:, 0]
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    # a few drawn values (hypothesis likes extremes), spread over the samples
    noise = st.lists(deviation, min_size=1, max_size=8).map(lambda pool: rng.choice(pool, t.size))
    umax = draw(table("controller", "umax_n"))
    signals = RunSignals(
        t_s=t,
        raw_pos=raw[:, 0],
        shaped_pos=shaped,
        x1=raw[:, 0] + draw(noise),
        x2=raw[:, 0] + draw(noise),
        effort_n=np.clip(draw(noise), -umax, umax),
        umax_n=umax,
    )
    return signals, draw(st.floats(0.0, 0.4 * wait))


def _numbers(tree: dict) -> list[float]:
    """Every number in a nested metrics dict."""
    values: list[float] = []
    for value in tree.values():
        if isinstance(value, dict):
            values += _numbers(value)
        elif value is not None:  # a metric the signals cannot give (the command unknown)
            values += [float(v) for v in np.atleast_1d(value)]
    return values


@FAST
@given(run_signals(st.floats(-1e6, 1e6)))
def test_metrics_are_finite_for_finite_signals(case):
    signals, settle_s = case
    metrics = compute_metrics(signals, settle_s=settle_s).to_dict()
    assert np.all(np.isfinite(_numbers(metrics))), metrics
    assert 0.0 <= metrics["effort"]["saturated_fraction"] <= 1.0


#: Largest |signal| drawn: the difference of two (|x2 - x1|) must be a float too.
SIGNAL_CEILING = 1e300


@overflows
@FAST
@given(run_signals(st.floats(-SIGNAL_CEILING, SIGNAL_CEILING)))
@example((RunSignals(
    t_s=np.arange(700) * 0.01,
    raw_pos=np.where((np.arange(700) >= 100) & (np.arange(700) < 400), 1.0, 0.0),
    shaped_pos=np.where((np.arange(700) >= 100) & (np.arange(700) < 400), 1.0, 0.0),
    x1=np.full(700, 1e200),
    x2=np.zeros(700),
    effort_n=np.zeros(700),
    umax_n=75.0,
), 0.0))  # fmt: skip
def test_metrics_are_finite_for_any_finite_signals(case):
    signals, settle_s = case
    metrics = compute_metrics(signals, settle_s=settle_s).to_dict()
    assert np.all(np.isfinite(_numbers(metrics))), metrics
