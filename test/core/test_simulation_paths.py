"""The offline simulator's two loops (compiled and numpy) against each other and the past.

``data/simulation_before.json`` holds the results of the simulator as it was before the
performance work (one Sensor call per batch element and step, einsum plant, numpy
controllers), written by ``data/record_simulation_before.py`` run on that code: every 97th
row of the state, the measurement and the effort, the saturated count and whole-run sums,
for the paper's four scenarios, a noisy and quantised sensor, and a mixed batch.

The recording was made on another CPU. Its ``expm`` (BLAS) gives a discrete plant a few
ulps apart from this machine's, so a recorded row is compared at TOLERANCE, never bit for
bit, and only where the run is not chaotic in the last bit: a change of k2 by one ulp
moves these runs by at most 2e-14 m, and this machine (AMD EPYC, AVX2) is 1.3e-14 m
from the recording. One row is chaotic: the SMC on m1 = 2 kg rides its 75 N limit
(lambda = 1000 /s is faster than the 1 kHz loop), where one ulp flips the clamp and the
runs part by 5e-2 m. That row is compared with its own run outside the batch instead,
bit for bit, in the same process. The two loops are compared with each other bit for bit.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from shaped_control.config import resolve_run
from shaped_control.core import simulation
from shaped_control.core.errors import ConfigError
from shaped_control.core.plant import Sensor, SensorBatch, SensorModel
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import simulate, simulate_batch

ROOT = Path(__file__).resolve().parents[2]
BEFORE = json.loads((Path(__file__).parent / "data" / "simulation_before.json").read_text())
STRIDE = 97
#: 1e5 times the last bit of 1 m, 1e4 times the largest difference another CPU gave on a
#: non-chaotic row (1.3e-14 m, 1.1e-13 N); any change of a law, a gain, a plant or a
#: sensor stream moves these rows by 1e-6 or more, so the comparison still fails on one.
TOLERANCE = 1e-9
#: The batch rows whose recorded values are chaotic in the last bit (see above).
CHAOTIC_ROWS = {1}
NOISY = {
    "noise_pos_m": 1e-4, "noise_vel_m_s": 2e-3, "resolution_m": 1e-5, "resolution_m_s": 1e-4,
    "seed": 7,
}  # fmt: skip


def _scenario(name, **plant):
    return resolve_run(
        [ROOT / "config" / f"{name}.yaml"], values={"plant": plant} if plant else None
    ).scenario


def _assert_as_before(result, before):
    assert len(result.t_s) == before["n"]
    rows = slice(None, None, STRIDE)
    for name, values in (
        ("state", result.state),
        ("measured", result.measured),
        ("effort_n", result.effort_n),
    ):
        np.testing.assert_allclose(
            values[rows], np.array(before[name]), rtol=0, atol=TOLERANCE, err_msg=name
        )
    assert int(result.saturated.sum()) == before["saturated"]
    assert np.abs(result.state).sum() == pytest.approx(before["abs_sum_state"], rel=TOLERANCE)
    assert np.abs(result.measured).sum() == pytest.approx(before["abs_sum_measured"], rel=TOLERANCE)
    assert np.abs(result.effort_n).sum() == pytest.approx(before["abs_sum_effort"], rel=TOLERANCE)


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize(
    "name", ["pid_unshaped", "pid_zv", "smc_unshaped", "smc_zvd", "pid_zv_noisy"]
)
@pytest.mark.slow
def test_each_loop_gives_the_results_of_before(name, compiled):
    scenario = _scenario(name.removesuffix("_noisy"), **(NOISY if name.endswith("_noisy") else {}))
    _assert_as_before(simulate(scenario, compiled=compiled), BEFORE[name])


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.slow
def test_a_mixed_batch_gives_the_results_of_before(compiled):
    """Per-element sensor streams (two seeds, a quiet one, one only quantised) and plants.

    The chaotic row (m1 = 2 kg) is its own run outside the batch, bit for bit: a batch
    that gave it another element's plant, sensor or length would part from it at once.
    """
    batch = [
        _scenario("smc_zvd", **NOISY),
        _scenario("smc_zvd", m1_kg=2.0),
        _scenario("smc_zvd", noise_pos_m=3e-4, seed=3, m1_kg=8.0),
        _scenario("smc_zvd", resolution_m=2e-4, k1_n_m=1.0),
    ]
    results = simulate_batch(batch, compiled=compiled)
    for row, (result, before) in enumerate(zip(results, BEFORE["smc_zvd_batch"], strict=True)):
        assert len(result.t_s) == before["n"]
        if row not in CHAOTIC_ROWS:
            _assert_as_before(result, before)
            continue
        alone = simulate(batch[row], compiled=compiled)
        steps = len(alone.t_s)
        assert steps < len(result.t_s)  # the batch runs on to its longest element's end
        for name in ("state", "measured", "effort_n", "command_n", "saturated"):
            np.testing.assert_array_equal(
                getattr(result, name)[:steps], getattr(alone, name), err_msg=name
            )


def _values(controller=None, plant=None, shaper="zv"):
    return Scenario.from_params(
        {
            "controller": {"ros__parameters": controller or {}},
            "shaper": {"ros__parameters": {"type": shaper}},
            "plant": {"ros__parameters": plant or {}},
        }
    )


CASES = {
    "pid measurement, filter, tight limits, substeps": [
        _values(
            {"derivative_on": "measurement", "derivative_filter_s": 0.01, "umax_n": 20.0},
            {"substeps": 3},
        ),
        _values(
            {"derivative_on": "measurement", "integral_limit_n": 2.0, "ki": 900.0},
            {"umax_n": 12.0, "substeps": 3, "noise_pos_m": 1e-3, "seed": 4},
        ),
    ],
    "smc sign switching, quantised": [
        _values({"type": "smc", "smc_switching": "sign"}, {"resolution_m_s": 1e-3}, "zvd"),
        _values(
            {"type": "smc", "smc_switching": "sign", "smc_lambda": 50.0}, {"m1_kg": 7.0}, "zvd"
        ),
    ],
    "smc boundary layer, fixed duration": [
        _values(
            {"type": "smc", "smc_boundary_layer": 0.5, "umax_n": 30.0},
            {"duration_s": 3.0, "noise_vel_m_s": 0.01},
        ),
    ],
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_compiled_loop_equals_the_numpy_loop(case):
    """The compiled loop is the numpy loop's twin: same numbers, same end, same flags."""
    numpy_runs = simulate_batch(CASES[case], compiled=False)
    compiled_runs = simulate_batch(CASES[case], compiled=True)
    for a, b in zip(numpy_runs, compiled_runs, strict=True):
        assert len(a.t_s) == len(b.t_s)
        for name in ("state", "measured", "effort_n", "command_n"):
            np.testing.assert_allclose(
                getattr(b, name), getattr(a, name), rtol=1e-12, atol=1e-12, err_msg=name
            )
        np.testing.assert_array_equal(a.saturated, b.saturated)
    assert any(run.saturated.any() for run in numpy_runs)  # the limits were exercised


def test_a_batch_of_mixed_options_is_refused_by_both_loops():
    runs = [_values(), _values({"derivative_on": "measurement"})]
    for compiled in (True, False):
        with pytest.raises(ConfigError, match=r"derivative_on=.* differs"):
            simulate_batch(runs, compiled=compiled)


@pytest.mark.parametrize("controller", ["pid", "smc"])
def test_insane_references_are_refused_alike_by_both_loops(controller, monkeypatch):
    """NaN and out-of-range inputs give zero effort and keep the state, in both loops."""
    original = simulation._Loop.__init__

    def poisoned(self, scenarios, plan, length):
        original(self, scenarios, plan, length)
        self.shaped, self.rows = np.stack([self.shaped[0], self.shaped[0]]), np.arange(2)
        self.reference = np.stack([self.reference[0], self.reference[0]])
        self.shaped[:, 100:105] = np.nan
        self.shaped[1, 600:603, 1] = 1e7

    monkeypatch.setattr(simulation._Loop, "__init__", poisoned)
    runs = [_values({"type": controller}, {"duration_s": 1.0}) for _ in range(2)]
    numpy_runs = simulate_batch(runs, compiled=False)
    compiled_runs = simulate_batch(runs, compiled=True)
    for a, b in zip(numpy_runs, compiled_runs, strict=True):
        for name in ("state", "measured", "effort_n", "command_n"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-12, atol=1e-12)
        assert (b.command_n[100:105] == 0.0).all()
    assert (compiled_runs[1].command_n[600:603] == 0.0).all()
    assert (compiled_runs[0].command_n[600:603] != 0.0).all()


def test_the_sensor_batch_draws_what_each_sensor_draws_step_by_step():
    models = [
        SensorModel(noise_pos_m=1e-3, noise_vel_m_s=1e-2, seed=11),
        SensorModel(),
        SensorModel(noise_vel_m_s=0.1, resolution_m=1e-3, seed=2),
    ]
    rng = np.random.default_rng(0)
    states = rng.standard_normal((50, 3, 4))
    batch = SensorBatch(models)
    normals = np.concatenate([batch.normals(7), batch.normals(43)], axis=1)  # split draws
    sensors = [Sensor(m) for m in models]
    for k in range(50):
        expected = np.array([sensor.measure(states[k, b]) for b, sensor in enumerate(sensors)])
        np.testing.assert_array_equal(batch.measure(states[k], normals[:, k]), expected)
