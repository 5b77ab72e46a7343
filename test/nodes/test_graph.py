"""The composed graph over real DDS: lockstep equals the offline simulation; realtime runs."""

from __future__ import annotations

import time

import numpy as np
import pytest
from node_helpers import SHORT_TRAJECTORY, WAIT_S, offline, stop_when

from shaped_control.nodes.graph import Graph, run_graph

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

    result = run_graph(params_file, values=values, wall_timeout_s=WAIT_S)

    assert result.finished
    assert len(result.t_s) == len(expected.t_s) == 3500
    np.testing.assert_array_equal(result.t_s, expected.t_s)
    np.testing.assert_allclose(result.x1, expected.x1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.x2, expected.x2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.effort_n, expected.effort_n, rtol=0, atol=1e-9)
    assert np.abs(result.effort_n).max() <= 75.0
    assert not any(result.diagnostics.values()), result.diagnostics


def test_graph_with_recorder_records_every_step_and_still_equals_offline(config_dir, tmp_path):
    params_file = config_dir / "pid_zv.yaml"
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 1.5}}
    expected = offline(params_file, values)

    with Graph(
        params_file, values=values, recorder={"output_dir": str(tmp_path), "run_name": "run"}
    ) as graph:
        result = graph.run(wall_timeout_s=WAIT_S)
        counts = dict(graph.recorder.counts)

    np.testing.assert_allclose(result.x2, expected.x2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.effort_n, expected.effort_n, rtol=0, atol=1e-9)
    for topic in ("/clock", "/reference/raw", "/reference/shaped", "/plant/measured"):
        assert counts[topic] == 1500, (topic, counts)
    assert counts["/plant/effort"] == counts["/plant/truth"] == 1500
    assert (tmp_path / "run" / "metadata.yaml").is_file()


def test_realtime_composed_graph_runs_on_wall_clock_timers():
    values = {
        "/**": {"mode": "realtime", "control_period_s": 0.005},
        "trajectory": {**SHORT_TRAJECTORY, "start_delay_s": 0.0},
        "plant": {"duration_s": 1.0},
    }
    result = run_graph(values=values, wall_timeout_s=WAIT_S)

    assert result.finished  # the plant integrated its 200 periods of 5 ms
    # one row per tick: a late tick integrates the periods it missed (how many ticks come
    # late depends on the machine's load, so only the periods' sum is fixed)
    assert 2 < len(result.t_s) <= 200
    assert np.all(np.diff(result.t_s) > 0)
    # wall-clock paced, not as fast as possible: the ticks (stamped on the clock) span the
    # 200 periods (a loaded machine can only make the run longer, so no upper bound)
    assert result.t_s[-1] - result.t_s[0] > 0.95
    assert result.wall_s > 0.95
    assert np.abs(result.effort_n).max() <= 75.0
    assert result.x1.max() > 0.1  # the controller drove the plant along the ramp


def test_keep_running_goes_past_the_end_until_stopped():
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 0.0}}
    with Graph(values=values) as graph:
        end_s = graph.trajectory.duration_s + graph.shaper.duration_s
        past_end = round((end_s + 0.5) / graph.scenario.dt_s)
        # however loaded the machine: by steps, not wall time
        stop = stop_when(lambda: graph.plant.step_index >= past_end)
        result = graph.run(keep_running=True, stop=stop, wall_timeout_s=WAIT_S)
        stop.set()

    assert not result.finished
    assert result.t_s[-1] > end_s


def test_lockstep_nodes_take_sim_time_from_the_stamps_not_from_clock_subscriptions():
    """Only the trajectory (driven by it) subscribes to /clock; diagnostics carry sim time."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from shaped_control.nodes.qos import DIAGNOSTICS_QOS

    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 0.8}}
    with Graph(values=values) as graph:
        listener = Node("listener", context=graph.context)
        stamps: dict[str, int] = {}

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                stamps[status.name.split(":")[0]] = (
                    msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                )

        listener.create_subscription(
            DiagnosticArray, "/diagnostics", on_diagnostics, DIAGNOSTICS_QOS
        )
        graph.process.add(listener)
        result = graph.run(wall_timeout_s=WAIT_S)
        assert result.finished
        assert graph.plant.count_subscribers("/clock") == 1  # the trajectory's, no TimeSource
        assert all(not node.get_parameter("use_sim_time").value for node in graph.loop_nodes)
        graph.spin_once(0.05)  # the statuses the nodes' timers sent during the run
        stamps.clear()  # (on a loaded machine, a run takes seconds of wall time)
        for node in graph.loop_nodes:
            node.publish_diagnostics()
        deadline = time.monotonic() + WAIT_S
        while len(stamps) < 4 and time.monotonic() < deadline:
            graph.spin_once(0.05)
    last_ns = round(result.t_s[-1] * 1e9)
    assert stamps["plant"] == last_ns + 1_000_000  # the plant's time: the state after the last step
    assert stamps["controller"] == stamps["trajectory"] == last_ns  # the last step they handled
    assert stamps["shaper"] == last_ns
