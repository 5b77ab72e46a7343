import gc
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from shaped_control.config import resolve_run
from shaped_control.core import simulation
from shaped_control.core.errors import ConfigError
from shaped_control.core.metrics import RunSignals, compare_metrics, compute_metrics
from shaped_control.core.plant import SensorBatch
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import simulate, simulate_batch, simulate_metrics

CONFIG = Path(__file__).resolve().parents[2] / "config"


def scenario(controller="pid", shaper="zv", gains=None, **plant):
    return Scenario.from_params(
        {
            "controller": {"ros__parameters": {"type": controller, **(gains or {})}},
            "shaper": {"ros__parameters": {"type": shaper}},
            "plant": {"ros__parameters": plant},
        }
    )


@pytest.mark.parametrize(
    ("controller", "shaper", "least"), [("pid", "zv", 0.65), ("smc", "zvd", 0.9)]
)
def test_the_papers_conclusion_holds(controller, shaper, least):
    """With the paper's shaper the hidden mode's residual vibration drops a lot.

    Measured from the shaper's end (settle 0): PID's own loop mode (6.6 rad/s, zeta
    0.36) still rings there, and no shaper for the hidden mode removes it: 68 %.
    """
    runs = {name: simulate(scenario(controller, name)).signals() for name in ("none", shaper)}
    measured = compare_metrics(runs)  # one residual window for both
    unshaped, shaped = measured["none"], measured[shaper]
    reduction = 1.0 - shaped.residual.residual_vibration / unshaped.residual.residual_vibration
    assert reduction >= least, (
        f"{controller}+{shaper}: residual vibration only {reduction:.0%} smaller"
    )
    assert shaped.residual.residual_deviation < unshaped.residual.residual_deviation
    for metrics in (unshaped, shaped):
        assert metrics.effort.peak <= 75.0
    # the feedback tracks the measured mass well either way: the shaper is what helps m2
    assert unshaped.m1.max_error < unshaped.m2.max_error


def test_smc_is_robust_over_table_ii():
    """Figs. 10-11: SMC+ZVD with m1 and k1 at the ends of their ranges still tracks."""
    nominal = compute_metrics(simulate(scenario("smc", "zvd")).signals())
    for plant in ({"m1_kg": 2.0}, {"m1_kg": 8.0}, {"k1_n_m": 1.0}, {"k1_n_m": 10.0}):
        varied = compute_metrics(simulate(scenario("smc", "zvd", **plant)).signals())
        assert varied.m1.rms_error == pytest.approx(nominal.m1.rms_error, rel=0.05), plant
        assert varied.residual.residual_vibration < 0.01, plant


def test_batch_equals_single_runs():
    runs = [scenario("smc", "zvd", m1_kg=m1) for m1 in (2.0, 5.0, 8.0)]
    batched = simulate_batch(runs)
    # the batch runs until every plant has settled: each single run is a prefix of it
    for run, result in zip(runs, batched, strict=True):
        single = simulate(run)
        n = len(single.t_s)
        assert len(result.t_s) >= n
        np.testing.assert_allclose(result.state[:n], single.state, atol=1e-12)
        np.testing.assert_allclose(result.effort_n[:n], single.effort_n, atol=1e-9)


def test_batch_of_differing_controllers_equals_single_runs():
    runs = [
        scenario("pid", "zv", {"kp": 150.0, "ki": 100.0}, duration_s=2.0),
        scenario("pid", "zv", {"kd": 40.0, "umax_n": 30.0}, duration_s=2.0),
        scenario("pid", "zv", {"integral_limit_n": 5.0}, umax_n=10.0, duration_s=2.0),
    ]
    batched = simulate_batch(runs)
    for run, result in zip(runs, batched, strict=True):
        single = simulate(run)
        np.testing.assert_allclose(result.state, single.state, rtol=0, atol=1e-12)
        np.testing.assert_allclose(result.effort_n, single.effort_n, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(result.saturated, single.saturated)
    assert np.abs(batched[2].effort_n).max() == 10.0  # the plant's clamp
    assert batched[2].saturated.any() and not batched[0].saturated.any()


def test_batch_of_controllers_with_differing_options_is_refused():
    runs = [scenario("pid"), scenario("pid", gains={"derivative_on": "measurement"})]
    with pytest.raises(ConfigError, match=r"derivative_on=.* differs .* the PID controller"):
        simulate_batch(runs)


def test_the_run_ends_when_the_plant_has_settled():
    s = scenario("pid", "zv")
    result = simulate(s)
    assert len(result.t_s) > s.n_steps  # the PID loop is still moving at the end of the hold
    fixed = Scenario.from_params({"plant": {"ros__parameters": {"duration_s": 2.0}}})
    assert len(simulate(fixed).t_s) == 2000


def test_plant_clamps_at_its_own_limit_and_starts_where_told():
    weak = Scenario.from_params(
        {
            "plant": {
                "ros__parameters": {"umax_n": 5.0, "initial_position_m": 0.2, "duration_s": 1.0}
            }
        }
    )
    strong = Scenario.from_params(
        {"plant": {"ros__parameters": {"initial_position_m": 0.2, "duration_s": 1.0}}}
    )
    a, b = simulate(weak), simulate(strong)
    assert a.state[0, 0] == a.state[0, 2] == 0.2
    assert not np.allclose(a.state, b.state)  # the controller asks > 5 N: the plant clamps it


def test_lockstep_order_effort_answers_the_state_it_saw():
    result = simulate(scenario(), n_steps=50)
    assert result.t_s[1] == pytest.approx(0.001)
    np.testing.assert_array_equal(result.measured, result.state[:, :2])
    assert np.all(np.abs(result.effort_n) <= 75.0)


def test_batch_mismatch_is_refused():
    with pytest.raises(ConfigError, match="differ in the kind of controller"):
        simulate_batch([scenario("pid"), scenario("smc")])
    with pytest.raises(ConfigError, match="scenarios is empty"):
        simulate_batch([])


def test_metrics_window_is_found_in_the_references():
    result = simulate(scenario("pid", "zv"))
    metrics = compute_metrics(result.signals(), settle_s=0.0)
    start, end = metrics.residual.window_s
    assert start == pytest.approx(1.5 + 0.3146, abs=2e-3)  # arrival + ZV duration
    assert end == pytest.approx(4.5)


def test_metrics_refuse_a_reference_that_never_moves():
    t = np.arange(10) * 0.1
    flat = np.zeros(10)
    with pytest.raises(ConfigError, match="never leaves its start"):
        compute_metrics(RunSignals(t, flat, flat, flat, flat, flat, 75.0))


NOISY = {"noise_pos_m": 1e-4, "noise_vel_m_s": 2e-3, "resolution_m": 1e-5, "seed": 3}
#: The reduced root mean squares are summed in step order and scaled by a power of two,
#: the trace's pairwise and scaled by the largest value: a few ulps apart (5e-15 seen).
RMS_TOLERANCE = 1e-12


def _mixed(controller):
    """Runs that differ in plant, shaper, sensor noise and end rule (one fixed duration)."""
    return [
        scenario(controller, "zv"),
        scenario(controller, "zvd", m1_kg=4.0, **NOISY),
        scenario(controller, "none", m1_kg=6.0),
        scenario(controller, "zv", duration_s=7.0, k1_n_m=7.0),
    ]


def _assert_same_metrics(reduced, traced):
    """Every metric equal bit for bit, the root mean squares to RMS_TOLERANCE."""
    flat_reduced, flat_traced = reduced.to_dict(), traced.to_dict()
    for group, values in flat_traced.items():
        if not isinstance(values, dict):
            assert flat_reduced[group] == values, group
            continue
        for name, value in values.items():
            if name.startswith("rms"):
                assert flat_reduced[group][name] == pytest.approx(value, rel=RMS_TOLERANCE)
            else:
                assert flat_reduced[group][name] == value, f"{group}.{name}"


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("controller", ["pid", "smc"])
def test_reduced_metrics_equal_the_metrics_of_each_run_alone(controller, compiled):
    """simulate_metrics gives compute_metrics of each scenario simulated on its own."""
    runs = _mixed(controller)
    reduced = simulate_metrics(runs, compiled=compiled)
    for run, metrics in zip(runs, reduced, strict=True):
        _assert_same_metrics(metrics, compute_metrics(simulate(run, compiled=compiled).signals()))


def test_reduced_metrics_of_a_fixed_length_and_a_settle_time():
    runs = _mixed("pid")
    for run, metrics in zip(runs, simulate_metrics(runs, 6000, settle_s=0.4), strict=True):
        traced = compute_metrics(simulate(run, 6000).signals(), settle_s=0.4)
        _assert_same_metrics(metrics, traced)


def test_reduced_metrics_refuse_what_the_trace_refuses():
    with pytest.raises(ConfigError, match="shaped reference never reaches the target"):
        simulate_metrics([scenario("pid", "zv")], 1200)
    with pytest.raises(ConfigError, match="settle_s"):
        simulate_metrics([scenario("pid", "zv")], settle_s=-1.0)


def test_reduced_metrics_hold_no_trace_whatever_the_steps(monkeypatch):
    """Compiled, nothing per step is kept (noisy sensors draw a chunk at a time); the numpy
    fallback keeps one chunk: neither grows with the number of steps."""
    lengths, draws = [], []
    original, drawn = simulation._Loop.__init__, SensorBatch.noisy_normals

    def recorded(self, scenarios, plan, length):
        original(self, scenarios, plan, length)
        lengths.append(self.states.shape[1])

    def counted(self, n_steps):
        draws.append(n_steps)
        return drawn(self, n_steps)

    monkeypatch.setattr(simulation._Loop, "__init__", recorded)
    monkeypatch.setattr(SensorBatch, "noisy_normals", counted)
    monkeypatch.setattr(simulation, "REDUCED_CHUNK", 4096)
    runs = [scenario("pid", "zv"), scenario("pid", "zv", **NOISY)]
    for steps in (3000, 30_000):
        simulate_metrics(runs, steps, compiled=True)
    assert set(lengths) == {0}
    assert max(draws) == 4096 and sum(draws) == 33_000  # one sensor draws, a chunk a time
    lengths.clear()
    simulate_metrics(runs, 3000, compiled=False)
    assert lengths == [2048]


def test_reduction_without_numba_folds_as_compiled():
    """The numpy loop and plain Python reduce_steps (no numba) give the compiled bits."""
    for controller in ("smc", "pid"):
        runs = _mixed(controller)[:2]
        compiled = simulate_metrics(runs, 2500, compiled=True)
        plain = simulate_metrics(runs, 2500, compiled=False)
        assert [m.to_dict() for m in plain] == [m.to_dict() for m in compiled]


def test_reduced_metrics_leave_the_garbage_collector_as_they_found_it(monkeypatch):
    """The collector is off while a batch is reduced, then as it was: on, or off if off."""
    seen = []
    original = simulation.reduced_metrics

    def spying(*args: object) -> object:
        seen.append(gc.isenabled())
        return original(*args)

    monkeypatch.setattr(simulation, "reduced_metrics", spying)
    runs = _mixed("pid")[:2]
    try:
        simulate_metrics(runs, 2500)
        assert gc.isenabled()
        gc.disable()
        simulate_metrics(runs, 2500)
        assert not gc.isenabled()
    finally:
        gc.enable()
    assert seen == [False, False]


def parallel_check(controller: str) -> None:
    """Spread over two threads or run on one, the compiled loop gives the numpy loop's bits.

    simulate_metrics over two threads gives the metrics of one thread, of the loop compiled
    without prange and of the numpy loop with the Python fold, bit for bit.
    """
    import numba  # the caller skips without it

    simulation.PARALLEL_MIN_BATCH = 2  # a process of its own: nothing to restore
    runs = _mixed(controller) * 3  # more runs than threads, in several slices
    numba.set_num_threads(1)
    serial = simulate_batch(runs, 4000, compiled=True)
    serial_metrics = simulate_metrics(runs, compiled=True)
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    parallel = simulate_batch(runs, 4000, compiled=True)
    parallel_metrics = simulate_metrics(runs, compiled=True)  # prange over the batch
    simulation.PARALLEL_MIN_BATCH = len(runs) + 1
    serial_variant = simulate_metrics(runs, compiled=True)  # the loop compiled without prange
    simulation.PARALLEL_MIN_BATCH = 2
    numpy_metrics = simulate_metrics(runs, compiled=False)  # numpy loop, Python fold
    expected = [m.to_dict() for m in serial_metrics]
    for found in (parallel_metrics, serial_variant, numpy_metrics):
        assert [m.to_dict() for m in found] == expected
    plain = simulate_batch(runs, 4000, compiled=False)
    for one, two, three in zip(serial, parallel, plain, strict=True):
        for name in ("state", "measured", "effort_n", "command_n", "saturated"):
            assert np.array_equal(getattr(one, name), getattr(two, name)), name
            assert np.array_equal(getattr(one, name), getattr(three, name)), name


def test_the_parallel_loop_gives_the_serial_and_numpy_bits():
    """``parallel_check`` for both laws, in a fresh process: numba sizes its thread pool
    once per process, and a long test session may have launched it at one thread.
    """
    pytest.importorskip("numba")
    code = (
        f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); import test_simulation "
        "as t; t.parallel_check('pid'); t.parallel_check('smc')"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=900, check=False
    )
    assert done.returncode == 0, done.stderr[-3000:]


def test_reduced_metrics_in_a_window_shared_with_a_twin():
    """A twin measured in the window it shares with a row: compare_metrics' residual."""
    row, twin = scenario("pid", "zvd", m1_kg=4.5), scenario("pid", "none", m1_kg=4.5)
    shared = simulation.shared_residual_window([row, twin], settle_s=0.1)
    reduced = simulate_metrics([row, twin], settle_s=0.1, residual_s=[None, shared])
    traced = compare_metrics(
        {"row": simulate(row).signals(), "twin": simulate(twin).signals()}, settle_s=0.1
    )
    assert reduced[1].residual == traced["twin"].residual
    _assert_same_metrics(reduced[0], compute_metrics(simulate(row).signals(), settle_s=0.1))
    with pytest.raises(ConfigError, match="residual_s has 1 windows for 2 scenarios"):
        simulate_metrics([row, twin], residual_s=[shared])


def test_impulse_placement_is_a_parameter_and_barely_moves_the_residual():
    # SMC + ZVD, nominal plant: the modal split (default) and the linear one (each impulse's
    # sum and time kept) differ by O((wn dt)^2) in the shaper, and the residual with them
    residuals = {}
    for placement in ("modal", "linear"):
        scenario = resolve_run(
            [CONFIG / "smc_zvd.yaml"], values={"shaper": {"placement": placement}}
        ).scenario
        assert scenario.placement == placement
        residuals[placement] = compute_metrics(simulate(scenario).signals()).residual
    modal, linear = (residuals[p].residual_vibration for p in ("modal", "linear"))
    assert abs(linear / modal - 1) < 0.01 and 1e-3 < modal < 0.01
    with pytest.raises(ConfigError, match="placement"):
        resolve_run([CONFIG / "smc_zvd.yaml"], values={"shaper": {"placement": "grid"}})
