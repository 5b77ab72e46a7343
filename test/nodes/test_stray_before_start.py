"""A stray message before step 0 is refused, not taken as the run's first step (issue 21).

Before: a stray ``/clock`` or ``/reference/raw`` (or state) that came before the plant's
first step was taken as the first step by the node's step gate; the real step 0 was then
"stale" until the plant had re-sent it often enough to re-synchronise the gate, and the
start stalled for about 4 s (the plant's step time-outs). The proof counts events: the
strays are seen and dropped, the plant never times out, and the run equals the offline one.
"""

from __future__ import annotations

import numpy as np
import pytest
from node_helpers import SHORT_TRAJECTORY, WAIT_S, offline
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_control.nodes.graph import Graph
from shaped_control.nodes.messages import set_stamp
from shaped_control.nodes.qos import CHAIN_QOS

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STRAY_NS = 5_000_000_000  # on the step grid, well inside the run
#: Graph spins (of at most 10 ms each) to let a message through DDS: generous (as WAIT_S),
#: counted, not timed.
SPINS = int(WAIT_S / 0.01)


def _strays() -> dict[str, object]:
    tick = Clock()
    set_stamp(tick.clock, STRAY_NS)
    raw = JointTrajectory(joint_names=["m1"])
    raw.points = [JointTrajectoryPoint(positions=[5.0], velocities=[0.0], accelerations=[0.0])]
    set_stamp(raw.header.stamp, STRAY_NS)
    state = JointState(name=["m1"], position=[-10.0], velocity=[0.0])
    set_stamp(state.header.stamp, STRAY_NS)
    return {"/clock": tick, "/reference/raw": raw, "/plant/measured": state}


def _spin_until(graph: Graph, done) -> None:
    for _ in range(SPINS):
        if done():
            return
        graph.spin_once(0.01)
    raise AssertionError("the event never came")


def _dropped(node: Node, topic: str) -> int:
    return node.drops.by_topic().get(f"dropped_ahead {topic}", 0)


def _seen(node: Node, topic: str) -> bool:
    """The node has judged the stray: refused it, or taken it as its current step."""
    return _dropped(node, topic) == 1 or node._gate.current_ns == STRAY_NS


def test_stray_messages_before_step_0_change_nothing_and_delay_nothing(capfd):
    # a step time-out counts a stall; 30 s of wall time, so that a loaded machine's slow
    # step is none (the stall this guards against waits a time-out per re-send)
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 2.0, "step_timeout_s": 30.0}}
    expected = offline(None, values)
    with Graph(values=values) as graph:
        injector = Node("injector", context=graph.context)
        graph.process.add(injector)
        messages = _strays()
        publishers = {
            topic: injector.create_publisher(type(msg), topic, CHAIN_QOS)
            for topic, msg in messages.items()
        }
        _spin_until(graph, lambda: all(p.get_subscription_count() for p in publishers.values()))
        for topic, msg in messages.items():
            publishers[topic].publish(msg)
        gates = {
            "/clock": graph.trajectory,
            "/reference/raw": graph.shaper,
            "/plant/measured": graph.controller,
        }
        _spin_until(graph, lambda: all(_seen(node, topic) for topic, node in gates.items()))
        assert graph.plant.step_index == 0  # the strays came before step 0
        refused = {topic: _dropped(node, topic) for topic, node in gates.items()}
        result = graph.run(wall_timeout_s=WAIT_S)
        timeouts = graph.plant.step_timeouts
    capfd.readouterr()

    assert refused == dict.fromkeys(gates, 1)
    assert result.finished
    assert timeouts == 0  # no step waited for its effort: the start did not stall
    np.testing.assert_allclose(result.x1, expected.x1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.shaped_pos, expected.shaped[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.effort_n, expected.effort_n, rtol=0, atol=1e-9)
