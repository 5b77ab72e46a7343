"""A recommended SI shaper, from its params file, over the real graph: equal to offline."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from node_helpers import SHORT_TRAJECTORY, WAIT_S, offline
from rclpy.context import Context
from rclpy.parameter import Parameter

from shaped_control.commands.recommend.report import recommended_params_text as params_text
from shaped_control.core.discrete import discretize, shape_signal
from shaped_control.core.recommend import Band, recommend_shaper
from shaped_control.core.shapers import design_shaper
from shaped_control.nodes.graph import run_graph
from shaped_control.nodes.shaper import ShaperNode

pytestmark = pytest.mark.ros


def test_the_recommended_si_shaper_runs_in_the_graph_as_offline(config_dir, tmp_path, capfd):
    rec = recommend_shaper(Band.around(10.0, 0.05, 0.3), 0.05, 1e-3)
    assert rec.type == "si"
    written = tmp_path / "pid_si.yaml"
    written.write_text(params_text(rec, config_dir / "pid_zv.yaml"))
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 2.5}}
    expected = offline(written, values)

    result = run_graph(written, values=values, wall_timeout_s=WAIT_S)

    assert result.finished
    assert len(result.t_s) == len(expected.t_s) == 2500
    np.testing.assert_allclose(result.x2, expected.x2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.effort_n, expected.effort_n, rtol=0, atol=1e-9)
    # the shaper node shaped the reference with the recommended SI shaper, realised at 1 ms
    grid = discretize(rec.shaper, 1e-3)
    shaped = shape_signal(grid, np.asarray(result.raw_pos)[:, None])[:, 0]
    np.testing.assert_allclose(result.shaped_pos, shaped, rtol=0, atol=1e-12)
    assert np.abs(result.shaped_pos - result.raw_pos).max() > 0.05  # it did shape


def test_the_shaper_node_declares_the_si_band_and_redesigns_on_a_change():
    context = Context()
    rclpy.init(
        args=["test", "--ros-args", "-p", "type:=si", "-p", "si_width:=0.3"], context=context
    )
    node = ShaperNode(context=context)
    try:

        def designed(width):
            return discretize(design_shaper("si", 10.0, 0.05, si_width=width), 1e-3)

        np.testing.assert_array_equal(node.discrete.amplitudes, designed(0.3).amplitudes)
        refused = node.set_parameters([Parameter("si_width", value=2.0)])[0]
        assert not refused.successful
        assert refused.reason.startswith("shaper.si_width=2.0 is out of range")
        done = node.set_parameters([Parameter("si_width", value=0.6)])[0]
        assert done.successful, done.reason
        np.testing.assert_array_equal(node.discrete.delays, designed(0.6).delays)
        np.testing.assert_array_equal(node.discrete.amplitudes, designed(0.6).amplitudes)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
