"""The shaper node's multi-mode design over real DDS: lockstep equals the simulator, and the
extra modes are parameters like the others (typed, validated, settable at runtime)."""

from __future__ import annotations

import numpy as np
import pytest
from node_helpers import SHORT_TRAJECTORY, WAIT_S, offline
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import get_parameter_value
from test_params_reconfigure import Tuner, call

from shaped_control.core.discrete import discretize
from shaped_control.core.scenario import build_shaper
from shaped_control.nodes.graph import Graph, run_graph

pytestmark = pytest.mark.ros


def test_lockstep_graph_with_the_multi_mode_shaper_equals_offline_simulation(config_dir, capfd):
    params_file = config_dir / "pid_multimode.yaml"
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 2.5}}
    expected = offline(params_file, values)
    single = offline(config_dir / "pid_zv.yaml", values)

    result = run_graph(params_file, values=values, wall_timeout_s=WAIT_S)

    assert result.finished
    assert len(result.t_s) == len(expected.t_s) == 2500
    np.testing.assert_allclose(result.x1, expected.x1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.x2, expected.x2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.effort_n, expected.effort_n, rtol=0, atol=1e-9)
    # the design really is another one than ZV alone: the move ends 0.5 s later
    assert np.max(np.abs(expected.shaped[:, 0] - single.shaped[:, 0])) > 0.1
    assert not any(result.diagnostics.values()), result.diagnostics
    capfd.readouterr()


def test_extra_modes_change_at_runtime_together_and_refuse_mismatched_lengths(capfd):
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 1.0}}
    with Graph(values=values) as graph:
        tuner = Tuner(graph)
        assert tuner.describe("shaper", "extra_modes_wn_rad_s").type == (
            ParameterType.PARAMETER_DOUBLE_ARRAY
        )
        stored = tuner.get("shaper", "extra_modes_zeta")
        assert stored.type == ParameterType.PARAMETER_DOUBLE_ARRAY
        assert list(stored.double_array_value) == []
        single = graph.shaper.discrete.duration_s

        assert tuner.set_atomically(
            "shaper", extra_modes_wn_rad_s=[6.6], extra_modes_zeta=[0.36]
        ) == (True, "")
        expected = discretize(build_shaper(graph.shaper.parameters.values), 0.001)
        assert graph.shaper.discrete.duration_s == expected.duration_s > single + 0.4
        np.testing.assert_array_equal(graph.shaper.discrete.amplitudes, expected.amplitudes)

        [(ok, reason)] = tuner.set("shaper", extra_modes_zeta=[0.36, 0.2])
        assert not ok
        assert "extra_modes_wn_rad_s has 1 values" in reason
        assert "extra_modes_zeta has 2" in reason
        assert list(tuner.get("shaper", "extra_modes_zeta").double_array_value) == [0.36]

        # an empty list, as `ros2 param set ... "[]"` sends it (a boolean array), clears them
        client = tuner.node.create_client(
            SetParametersAtomically, "/shaper/set_parameters_atomically"
        )
        empty = [
            ParameterMsg(name=name, value=get_parameter_value("[]"))
            for name in ("extra_modes_wn_rad_s", "extra_modes_zeta")
        ]
        assert empty[0].value.type == ParameterType.PARAMETER_BOOL_ARRAY
        answer = call(graph, client, SetParametersAtomically.Request(parameters=empty)).result
        assert (answer.successful, answer.reason) == (True, "")
        assert graph.shaper.discrete.duration_s == single
        cleared = tuner.get("shaper", "extra_modes_wn_rad_s")
        assert cleared.type == ParameterType.PARAMETER_DOUBLE_ARRAY
        result = graph.run(wall_timeout_s=WAIT_S)
    assert result.finished
    capfd.readouterr()
