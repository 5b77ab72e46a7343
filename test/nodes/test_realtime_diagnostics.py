"""A realtime graph's plant reports the loop's lateness in its diagnostics."""

from __future__ import annotations

import math
import time

import pytest
from node_helpers import SHORT_TRAJECTORY, WAIT_S

from shaped_control.core.lateness import KEYS
from shaped_control.nodes.graph import Graph

pytestmark = pytest.mark.ros


def test_the_realtime_plant_s_diagnostics_carry_the_effort_s_lateness():
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from shaped_control.nodes.qos import DIAGNOSTICS_QOS

    values = {
        "/**": {"mode": "realtime", "control_period_s": 0.005},
        "trajectory": {**SHORT_TRAJECTORY, "start_delay_s": 0.0},
        "plant": {"duration_s": 1.5},
    }
    statuses: list[dict[str, str]] = []
    with Graph(values=values) as graph:
        listener = Node("listener", context=graph.context)

        def on_diagnostics(msg: DiagnosticArray) -> None:
            statuses.extend(
                {v.key: v.value for v in s.values} for s in msg.status if s.name == "plant: status"
            )

        listener.create_subscription(
            DiagnosticArray, "/diagnostics", on_diagnostics, DIAGNOSTICS_QOS
        )
        graph.process.add(listener)
        assert graph.run(wall_timeout_s=WAIT_S).finished
        graph.plant.publish_diagnostics()
        deadline = time.monotonic() + WAIT_S
        while not statuses and time.monotonic() < deadline:
            graph.spin_once(0.05)
    assert all(set(KEYS) <= set(status) for status in statuses), statuses
    counted = [s for s in statuses if int(float(s["lateness_efforts"])) > 0]
    assert counted, statuses  # the efforts of a second and a half of 5 ms periods
    for status in counted:
        p50, p99, top = (float(status[key]) for key in KEYS[:3])
        assert 0 <= p50 <= p99 <= top and math.isfinite(top)
