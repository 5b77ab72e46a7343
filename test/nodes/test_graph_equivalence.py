"""A lockstep run of the composed graph over real DDS equals the core's offline simulation."""

from __future__ import annotations

import numpy as np
import pytest
from node_helpers import SHORT_TRAJECTORY, offline

from shaped_control.nodes.graph import run_graph

pytestmark = pytest.mark.ros

NOISY_SENSOR = {"noise_pos_m": 1e-4, "noise_vel_m_s": 1e-3, "resolution_m": 1e-5, "seed": 7}


@pytest.mark.parametrize(
    ("scenario", "plant"),
    [("pid_zv", {}), ("smc_zvd", {}), ("pid_zv", NOISY_SENSOR)],
    ids=["pid_zv", "smc_zvd", "pid_zv_noisy_sensor"],
)
def test_lockstep_graph_equals_offline_simulation(config_dir, scenario, plant):
    params_file = config_dir / f"{scenario}.yaml"
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 3.5, **plant}}
    expected = offline(params_file, values)

    result = run_graph(params_file, values=values, wall_timeout_s=50.0)

    assert result.finished
    assert len(result.t_s) == len(expected.t_s) == 3500
    np.testing.assert_array_equal(result.t_s, expected.t_s)
    np.testing.assert_allclose(result.x1, expected.x1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.x2, expected.x2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.effort_n, expected.effort_n, rtol=0, atol=1e-9)
    assert np.abs(result.effort_n).max() <= 75.0
    assert not any(result.diagnostics.values()), result.diagnostics
