"""The plain-float paths a node takes once a step equal the array paths the simulator takes."""

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shaped_control.core.controllers import (
    DerivativeOn,
    PIDGains,
    SMCParams,
    Switching,
    make_controller,
)
from shaped_control.core.discrete import StreamingShaper, discretize, shape_signal
from shaped_control.core.plant import Sensor, SensorModel, TwoMassParams, TwoMassPlant, actuate
from shaped_control.core.scenario import Scenario
from shaped_control.core.shapers import design_shaper
from shaped_control.core.simulation import compiled_available, simulate

values = st.floats(min_value=-5.0, max_value=5.0, allow_nan=False)
#: Inputs a node may pass on: mostly sane, some non-finite or beyond SIGNAL_LIMIT.
inputs = st.one_of(values, values, values, st.sampled_from([np.nan, np.inf, -np.inf, 2e6]))
samples = st.lists(st.tuples(*[inputs] * 5), min_size=1, max_size=40)

CONTROLLERS = {
    "pid": PIDGains(kp=238.0, ki=186.0, kd=28.0, umax_n=20.0),
    "pid filtered, on measurement": PIDGains(
        kp=80.0, ki=400.0, kd=5.0, derivative_on=DerivativeOn.MEASUREMENT,
        derivative_filter_s=0.02, integral_limit_n=3.0, umax_n=10.0,
    ),
    "pid without integral": PIDGains(ki=0.0, umax_n=5.0),
    "smc": SMCParams(umax_n=15.0),
    "smc sign": SMCParams(switching=Switching.SIGN, smc_lambda=20.0, eta=2.0),
}  # fmt: skip


@pytest.mark.parametrize("name", CONTROLLERS)
@given(steps=samples, dts=st.lists(st.sampled_from([None, 1e-3, 5e-3]), min_size=40))
@settings(max_examples=60, deadline=None)
def test_one_controller_in_floats_steps_like_a_batch_of_one(name, steps, dts):
    single = make_controller(CONTROLLERS[name], 1e-3)
    batch = make_controller([CONTROLLERS[name]], 1e-3)
    for (r0, r1, r2, m0, m1), dt in zip(steps, dts, strict=False):
        effort = single.step((r0, r1, r2), (m0, m1), dt)
        expected = batch.step(np.array([[r0, r1, r2]]), np.array([[m0, m1]]), dt)
        assert isinstance(effort, float)
        assert effort == expected[0]  # bit for bit
        assert single.command == batch.command[0]
        assert single.saturated == bool(batch.saturated[0])
        assert abs(effort) <= single.umax_n


def test_a_runtime_update_keeps_the_float_path_equal():
    single = make_controller(CONTROLLERS["pid"], 1e-3)
    batch = make_controller([CONTROLLERS["pid"]], 1e-3)
    reference, measured = (0.3, 0.1, 0.0), (0.0, 0.0)
    for _ in range(20):
        single.step(reference, measured)
        batch.step(np.array([reference]), np.array([measured]))
    new = PIDGains(kp=100.0, ki=50.0, kd=10.0, umax_n=20.0)
    single.update(new)
    batch.update([new])
    for _ in range(20):
        assert (
            single.step(reference, measured)
            == batch.step(np.array([reference]), np.array([measured]))[0]
        )


@given(efforts=st.lists(st.floats(-75.0, 75.0), min_size=1, max_size=50))
@settings(max_examples=40, deadline=None)
def test_one_plant_step_in_floats_equals_the_array_step(efforts):
    plant = TwoMassPlant(TwoMassParams(), 1e-3, substeps=2)
    array_state = plant.initial_state(0.1)
    state = tuple(array_state.tolist())
    for effort in efforts:
        state = plant.step_one(state, effort)
        array_state = plant.step(array_state, effort)
        np.testing.assert_allclose(state, array_state, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize(
    "model",
    [
        SensorModel(),
        SensorModel(noise_pos_m=1e-4, noise_vel_m_s=1e-3, seed=7),
        SensorModel(resolution_m=1e-5, resolution_m_s=1e-4),
        SensorModel(noise_pos_m=2e-5, resolution_m=1e-5, seed=3),
    ],
    ids=["ideal", "noise", "resolution", "both"],
)
def test_one_measurement_in_floats_equals_the_array_measurement(model):
    floats, arrays = Sensor(model), Sensor(model)
    rng = np.random.default_rng(0)
    for state in rng.normal(scale=0.1, size=(200, 4)):
        assert floats.measure_one(tuple(state)) == tuple(arrays.measure(state).tolist())


@pytest.mark.parametrize("kind", ["zv", "zvd", "ei"])
def test_the_streaming_shaper_equals_offline_shaping_bit_for_bit(kind):
    shaper = discretize(design_shaper(kind, 12.0, 0.05), 1e-3)
    signal = np.random.default_rng(1).normal(size=(700, 3))
    stream = StreamingShaper(shaper)
    streamed = np.array([stream.step(tuple(sample)) for sample in signal])
    np.testing.assert_array_equal(streamed, shape_signal(shaper, signal))


def _scenario(controller, plant):
    return Scenario.from_params(
        {
            "controller": {"ros__parameters": controller},
            "shaper": {"ros__parameters": {"type": "zvd"}},
            "plant": {"ros__parameters": plant},
        }
    )


NODE_CASES = {
    "pid on measurement, filtered, noisy, quantised, saturating": _scenario(
        {"derivative_on": "measurement", "derivative_filter_s": 0.01, "ki": 900.0, "umax_n": 12.0},
        {"substeps": 3, "noise_pos_m": 1e-4, "resolution_m_s": 1e-3, "seed": 4, "umax_n": 10.0},
    ),
    "smc, light m1, noisy and quantised (chaotic)": _scenario(
        {"type": "smc"},
        {"m1_kg": 2.0, "noise_pos_m": 1e-4, "noise_vel_m_s": 2e-3, "resolution_m": 1e-5, "seed": 7},
    ),
    "smc sign switching, quantised": _scenario(
        {"type": "smc", "smc_switching": "sign", "smc_lambda": 50.0}, {"resolution_m_s": 1e-3}
    ),
}


@pytest.mark.skipif(not compiled_available(), reason="numba is not installed")
@pytest.mark.parametrize("case", list(NODE_CASES))
def test_the_nodes_float_path_runs_the_compiled_loop_bit_for_bit(case):
    """One controller, sensor, actuator and plant in floats call the laws the batch compiles.

    The same functions, the same operations: equal to the last bit, on any machine, even
    where a chaotic run would part at the first difference.
    """
    scenario, n = NODE_CASES[case], 3000
    run = simulate(scenario, n, compiled=True)
    controller = make_controller(scenario.controller, scenario.dt_s)
    plant = TwoMassPlant(scenario.plant, scenario.dt_s, scenario.substeps)
    sensor = Sensor(scenario.sensor)
    state = tuple(plant.initial_state(scenario.initial_position_m).tolist())
    for k in range(n):
        assert state == tuple(run.state[k])
        measured = sensor.measure_one(state)
        assert measured == tuple(run.measured[k])
        effort, clamped = actuate(
            controller.step(tuple(run.shaped[k]), measured), scenario.actuator_limit_n
        )
        assert (controller.command, effort) == (run.command_n[k], run.effort_n[k])
        assert (controller.saturated or clamped) == run.saturated[k]
        state = plant.step_one(state, effort)
    assert run.saturated.any()


def test_a_diverged_reading_is_quantised_as_the_array_path_quantises_it():
    """A reading beyond the quantiser's range stays inf or NaN (no OverflowError)."""
    sensor = Sensor(SensorModel(resolution_m=1e-10, resolution_m_s=1e-3))
    for state in [(1e300, np.inf, 0.0, 0.0), (np.nan, -1e308, 0.0, 0.0)]:
        with np.errstate(over="ignore", invalid="ignore"):
            expected = sensor.measure(np.array(state))
        np.testing.assert_array_equal(sensor.measure_one(state), expected)


def test_the_laws_load_without_numba():
    """The nodes import the laws (through controllers and plant) but never numba itself."""
    code = (
        "import sys\n"
        "import shaped_control.core.controllers, shaped_control.core.plant\n"
        "print('numba' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["False"]
