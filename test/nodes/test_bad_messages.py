"""Non-finite, mis-named and stale messages are dropped, counted, and never reach the actuator."""

from __future__ import annotations

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from node_helpers import SHORT_TRAJECTORY, WAIT_S, offline
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_control.nodes.graph import Graph
from shaped_control.nodes.messages import set_stamp
from shaped_control.nodes.qos import CHAIN_QOS, DIAGNOSTICS_QOS

pytestmark = pytest.mark.ros

NAN = float("nan")
PERIOD_NS = 1_000_000


def joint_state(stamp_ns: int, name: list[str], **fields: list[float]) -> JointState:
    msg = JointState(name=name, **fields)
    set_stamp(msg.header.stamp, stamp_ns)
    return msg


def reference(stamp_ns: int, name: list[str], values: tuple[float, float, float]):
    msg = JointTrajectory(joint_names=name)
    msg.points = [
        JointTrajectoryPoint(
            positions=[values[0]], velocities=[values[1]], accelerations=[values[2]]
        )
    ]
    set_stamp(msg.header.stamp, stamp_ns)
    return msg


class Injector(Node):
    """Publishes a bad message of every kind on every input of the loop, 50 times a second."""

    def __init__(self, graph: Graph) -> None:
        super().__init__("injector", context=graph.context)
        self.graph = graph
        self.effort = self.create_publisher(JointState, "/plant/effort", CHAIN_QOS)
        self.measured = self.create_publisher(JointState, "/plant/measured", CHAIN_QOS)
        self.shaped = self.create_publisher(JointTrajectory, "/reference/shaped", CHAIN_QOS)
        self.raw = self.create_publisher(JointTrajectory, "/reference/raw", CHAIN_QOS)
        self.statuses: dict[str, dict[str, str]] = {}
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, DIAGNOSTICS_QOS)
        self.create_timer(0.02, self._inject)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.statuses[status.name] = {kv.key: kv.value for kv in status.values}

    def _inject(self) -> None:
        now = self.graph.plant.time_ns
        if now < 20 * PERIOD_NS or self.graph.plant.done:
            return
        old = now - 10 * PERIOD_NS
        self.effort.publish(joint_state(now, ["m1"], effort=[NAN]))
        self.effort.publish(joint_state(now, ["m2"], effort=[1.0]))
        self.effort.publish(joint_state(old, ["m1"], effort=[50.0]))
        self.measured.publish(joint_state(now, ["m1"], position=[NAN], velocity=[0.0]))
        self.measured.publish(
            joint_state(now, ["m1", "m2"], position=[0.0, 0.0], velocity=[0.0, 0.0])
        )
        self.measured.publish(joint_state(old, ["m1"], position=[0.3], velocity=[0.0]))
        self.shaped.publish(reference(now, ["m1"], (0.0, 0.0, float("inf"))))
        self.shaped.publish(reference(now, ["x"], (0.0, 0.0, 0.0)))
        self.shaped.publish(reference(old, ["m1"], (0.5, 0.0, 0.0)))
        self.raw.publish(reference(now, ["m1"], (NAN, 0.0, 0.0)))


def test_bad_messages_are_dropped_counted_and_never_reach_the_actuator(capfd):
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 2.0}}
    expected = offline(None, values)
    with Graph(values=values) as graph:
        injector = Injector(graph)
        graph.process.add(injector)
        result = graph.run(wall_timeout_s=WAIT_S)
        injector.statuses.clear()
        controller_drops = graph.controller.drops.by_reason()
        graph.controller.publish_diagnostics()
        plant_drops = graph.plant.drops.by_reason()
        graph.plant.publish_diagnostics()
        deadline = time.monotonic() + WAIT_S
        wanted = {"controller: status", "plant: status"}  # the run's final ones may come too
        while not wanted <= injector.statuses.keys() and time.monotonic() < deadline:
            graph.spin_once(0.01)
        shaper_drops = graph.shaper.drops.by_reason()
    logged = capfd.readouterr().err

    assert result.finished
    np.testing.assert_allclose(result.x1, expected.x1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.x2, expected.x2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.effort_n, expected.effort_n, rtol=0, atol=1e-9)
    counts = result.diagnostics
    for node in ("controller", "plant"):
        for reason in ("non_finite", "misnamed", "stale"):
            assert counts[f"{node}_dropped_{reason}"] > 0, (node, reason, counts)
    assert shaper_drops["dropped_non_finite"] > 0
    controller = injector.statuses["controller: status"]
    plant = injector.statuses["plant: status"]
    for reason, count in controller_drops.items():
        assert int(controller[reason]) == count
    for reason, count in plant_drops.items():
        assert int(plant[reason]) == count
    # each node warns on its own log (throttled: the first drop is there)
    assert "[controller]: dropped a " in logged
    assert "[plant]: dropped a non_finite message on /plant/effort (1 so far)" in logged
    assert "[shaper]: dropped a non_finite message on /reference/raw (1 so far)" in logged
