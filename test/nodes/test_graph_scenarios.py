"""Every scenario file runs the composed graph to its end with the paper's qualitative result."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest
from node_helpers import WAIT_S

from shaped_control.config import resolve_run
from shaped_control.core.discrete import discretize, shape_signal
from shaped_control.core.metrics import RunSignals, compare_metrics, compute_metrics
from shaped_control.nodes.graph import GraphResult, run_graph

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CONFIG = Path(__file__).resolve().parents[2] / "config"
#: Each shaped scenario and the unshaped run it improves on.
SHAPED = {
    "pid_zv": "pid_unshaped",
    "pid_multimode": "pid_unshaped",
    "smc_zvd": "smc_unshaped",
    "smc_zvd_m1_2kg": "smc_unshaped",
    "smc_zvd_m1_8kg": "smc_unshaped",
    "smc_zvd_k1_1": "smc_unshaped",
    "smc_zvd_k1_10": "smc_unshaped",
    # the paper's matrix (`shaped-control paper`): each controller with the other's shaper,
    # and the ends of Table II for b1
    "pid_zvd": "pid_unshaped",
    "smc_zv": "smc_unshaped",
    "smc_zvd_b1_0_5": "smc_unshaped",
    "smc_zvd_b1_1_3": "smc_unshaped",
    # sensors that hide the mode: noise and coarse resolution on mass 1
    "pid_zv_noise": "pid_unshaped",
    "pid_zv_resolution": "pid_unshaped",
    "smc_zvd_noise": "smc_unshaped",
    "smc_zvd_resolution": "smc_unshaped",
}
UNSHAPED = sorted(set(SHAPED.values()))
#: The excitations of commissioning: identified offline in test/core/test_identify.py, and
#: over the graph, recorded, in test_commissioning.py.
COMMISSIONING = ["commissioning", "commissioning_smc"]


@cache
def run(name: str) -> tuple[GraphResult, RunSignals]:
    """The graph's run of config/<name>.yaml and its signals (each file runs once)."""
    path = CONFIG / f"{name}.yaml"
    result = run_graph(path, wall_timeout_s=WAIT_S)
    scenario = resolve_run([path]).scenario
    raw = scenario.trajectory.sample(result.t_s)
    shaped = shape_signal(discretize(scenario.shaper, scenario.dt_s), raw)
    signals = RunSignals(
        result.t_s, raw[:, 0], shaped[:, 0], result.x1, result.x2, result.effort_n, 75.0
    )
    return result, signals


def test_every_scenario_file_is_tested():
    assert sorted(p.stem for p in CONFIG.glob("*.yaml")) == sorted(
        [*SHAPED, *UNSHAPED, *COMMISSIONING]
    )


@pytest.mark.parametrize("name", UNSHAPED)
def test_unshaped_run_leaves_mass_2_vibrating(name):
    result, signals = run(name)
    assert result.finished
    assert np.abs(result.effort_n).max() <= 75.0
    assert compute_metrics(signals).residual.residual_vibration > 0.05


@pytest.mark.parametrize("name", sorted(SHAPED))
def test_shaped_run_cancels_the_residual_vibration(name):
    result, signals = run(name)
    _, unshaped_signals = run(SHAPED[name])
    # one window for both, 0.5 s after the shaper: the PID loop's own transient left out
    compared = compare_metrics({"shaped": signals, "unshaped": unshaped_signals}, settle_s=0.5)
    metrics, unshaped = compared["shaped"], compared["unshaped"]
    assert result.finished
    assert np.abs(result.effort_n).max() <= 75.0
    assert metrics.residual.residual_vibration < 0.2 * unshaped.residual.residual_vibration
    # The plant came to rest at the start position (the run ended by itself).
    assert abs(result.x1[-1]) < 1e-2 and abs(result.x2[-1]) < 1e-2
