"""A restarted lockstep shaper never publishes a step the loop has used already.

Its history is rebuilt from the trajectory's kept samples, silently: a rebuilt value can
differ from the one the loop used (when the kept samples do not reach back to t = 0), and
a recorder would store both. Every stamp on /reference/shaped must carry one value.
"""

from __future__ import annotations

import numpy as np
import pytest
from node_helpers import offline
from rclpy.node import Node
from rclpy.qos import QoSProfile
from trajectory_msgs.msg import JointTrajectory

from shaped_control.bag.cdr import leading_stamp_ns
from shaped_control.nodes import shaper as shaper_module
from shaped_control.nodes import trajectory as trajectory_module
from shaped_control.nodes.graph import Graph
from shaped_control.nodes.qos import CHAIN_QOS, RAW_HISTORY_QOS
from shaped_control.nodes.shaper import ShaperNode

pytestmark = pytest.mark.ros

#: The trajectory keeps this many samples here (10,000 in the package: DDS hands such a
#: history to a late joiner at a few hundred samples a second), more than the shaper's
#: impulse sequence lasts; the restart comes once they no longer reach back to t = 0,
#: during the ramp (raw and shaped differ).
KEPT = 1000
RESTART_STEP = 2000


def qos_fields(profile: QoSProfile) -> dict[str, object]:
    """The policies of ``profile``, to build a copy with another depth."""
    names = ("history", "depth", "reliability", "durability")
    return {name: getattr(profile, name) for name in names}


RAMP = {"start_delay_s": 0.1, "ramp_s": 3.0, "wait_s": 0.5, "return_s": 0.5, "hold_s": 0.2}


def test_a_restarted_shaper_rebuilds_its_history_without_publishing_it(capfd, monkeypatch):
    kept = QoSProfile(**{**qos_fields(RAW_HISTORY_QOS), "depth": KEPT})
    for module in (shaper_module, trajectory_module):
        monkeypatch.setattr(module, "RAW_HISTORY_QOS", kept)
    values = {"trajectory": RAMP, "plant": {"duration_s": 4.5}}
    expected = offline(None, values)
    published: dict[int, set[bytes]] = {}
    with Graph(values=values) as graph:
        listener = graph.process.add(Node("listener", context=graph.context))

        def heard(data: bytes) -> None:
            published.setdefault(leading_stamp_ns(data), set()).add(bytes(data[8:]))

        listener.create_subscription(
            JointTrajectory, "/reference/shaped", heard, CHAIN_QOS, raw=True
        )
        killed: list[ShaperNode] = []

        def restart() -> None:
            if graph.plant.step_index < RESTART_STEP or killed:
                return
            old = graph.shaper
            graph.process.executor.remove_node(old)
            killed.append(old)
            new = ShaperNode(context=graph.context, record_history=True)
            new.history = old.history
            graph.shaper = new
            graph.process.add(new)

        listener.create_timer(0.002, restart)
        result = graph.run(wall_timeout_s=120.0)
        new = graph.shaper
        for old in killed:
            old.destroy_node()
    capfd.readouterr()
    assert killed and result.finished
    assert new.rebuilding is False and new.withheld == KEPT  # the kept samples, unpublished
    twice = {stamp: len(v) for stamp, v in published.items() if len(v) > 1}
    assert not twice, f"stamps published with two values: {sorted(twice)[:5]}"
    np.testing.assert_allclose(result.x1, expected.x1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.shaped_pos, expected.shaped[:, 0], rtol=0, atol=1e-12)
