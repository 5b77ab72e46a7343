"""The trajectory node: publishes the ramp-wait-return reference on /reference/raw.

Lockstep: one reference sample per /clock tick, stamped with the tick, from a reliable
subscription of its own (the time source's /clock subscription is best effort, depth 1).
Realtime: a wall-clock timer at the control period, time counted from the first tick.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from shaped_control.core.parameters import NodeValues, TimeModel
from shaped_control.core.scenario import build_trajectory
from shaped_control.core.trajectory import RampWaitReturn
from shaped_control.nodes import messages
from shaped_control.nodes.params import NodeParameters
from shaped_control.nodes.qos import CHAIN_QOS
from shaped_control.nodes.spin import run_node
from shaped_control.nodes.usage import node_usage, topic


class TrajectoryNode(Node):
    """Samples the reference at each tick of the plant's clock (or of a wall timer)."""

    def __init__(self, node_name: str = "trajectory", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.parameters = NodeParameters(self, "trajectory", build_trajectory, self._apply)
        self.trajectory: RampWaitReturn = build_trajectory(self.parameters.values)
        self._writer = messages.ReferenceWriter()
        self._publisher = self.create_publisher(JointTrajectory, messages.REFERENCE_RAW, CHAIN_QOS)
        if self.parameters.mode is TimeModel.LOCKSTEP:
            self.set_parameters([Parameter("use_sim_time", value=True)])
            self.create_subscription(Clock, messages.CLOCK, self._on_clock, CHAIN_QOS)
        else:
            self._start_ns: int | None = None
            self.create_timer(self.parameters.values["control_period_s"], self._on_timer)

    @property
    def duration_s(self) -> float:
        """Length of the reference (s)."""
        return self.trajectory.duration_s

    def _apply(self, values: NodeValues, changed: frozenset[str]) -> None:
        self.trajectory = build_trajectory(values)

    def _publish(self, time_ns: int, elapsed_ns: int) -> None:
        sample = self.trajectory.sample(elapsed_ns / messages.NS_PER_S)
        self._publisher.publish(self._writer.fill(time_ns, sample))

    def _on_clock(self, msg: Clock) -> None:
        time_ns = messages.stamp_ns(msg.clock)
        self._publish(time_ns, time_ns)

    def _on_timer(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if self._start_ns is None:
            self._start_ns = now_ns
        self._publish(now_ns, now_ns - self._start_ns)


USAGE = node_usage(
    "trajectory",
    __doc__,
    publishes=[topic(messages.REFERENCE_RAW, "the reference at t_k")],
    subscribes=[topic(messages.CLOCK, "lockstep: one sample per tick")],
)


def main(args: Sequence[str] | None = None) -> int:
    """The ``trajectory`` executable."""
    return run_node(TrajectoryNode, USAGE, args)


if __name__ == "__main__":
    sys.exit(main())
