"""The trajectory node: publishes the ramp-wait-return reference on /reference/raw.

Lockstep: one reference sample per /clock tick, stamped with the tick, from a reliable
subscription of its own (the time source's /clock subscription is best effort, depth 1).
Ticks are judged by the step gate (core/freshness): the next step and a repeat (the plant
re-sending a step, answered again) are taken; a tick off the grid, ahead or behind is
refused, until the clock has really moved (a restarted plant, a looped replay).
Realtime: a wall-clock timer at the control period, time counted from the first tick; a
clock that goes back restarts the count.
The publisher keeps the last samples for late joiners (``RAW_HISTORY_QOS``): a restarted
shaper rebuilds its history from them.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory

from shaped_control.core.freshness import StampVerdict, StepGate
from shaped_control.core.parameters import NodeValues, TimeModel
from shaped_control.core.scenario import build_trajectory, period_ns
from shaped_control.core.trajectory import RampWaitReturn
from shaped_control.nodes import diagnostics, messages
from shaped_control.nodes.diagnostics import DropCounter
from shaped_control.nodes.params import NodeParameters
from shaped_control.nodes.qos import CHAIN_QOS, DIAGNOSTICS_QOS, RAW_HISTORY_QOS
from shaped_control.nodes.spin import run_node
from shaped_control.nodes.usage import node_usage, topic

#: Wall-clock period of the diagnostics (s).
DIAGNOSTICS_PERIOD_S = 1.0


class TrajectoryNode(Node):
    """Samples the reference at each tick of the plant's clock (or of a wall timer)."""

    def __init__(self, node_name: str = "trajectory", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.parameters = NodeParameters(self, "trajectory", build_trajectory, self._apply)
        self.trajectory: RampWaitReturn = build_trajectory(self.parameters.values)
        self._writer = messages.ReferenceWriter()
        self._publisher = self.create_publisher(
            JointTrajectory, messages.REFERENCE_RAW, RAW_HISTORY_QOS
        )
        self.drops = DropCounter(self.get_logger())
        self.samples = 0
        self._gate = StepGate(period_ns(self.parameters.values["control_period_s"]))
        self._diagnostics_pub = self.create_publisher(
            DiagnosticArray, messages.DIAGNOSTICS, DIAGNOSTICS_QOS
        )
        self.create_timer(
            DIAGNOSTICS_PERIOD_S,
            self.publish_diagnostics,
            clock=RosClock(clock_type=ClockType.STEADY_TIME),
        )
        self._lockstep = self.parameters.mode is TimeModel.LOCKSTEP
        self._last_ns = -1  # lockstep: the tick answered last (the node's sim time)
        if self._lockstep:  # driven by /clock's stamps: the node's own clock is unused
            self.create_subscription(Clock, messages.CLOCK, self._on_clock, CHAIN_QOS, raw=True)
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
        sample = self.trajectory.sample_one(elapsed_ns / messages.NS_PER_S)
        self._publisher.publish(self._writer.fill(time_ns, sample))
        self.samples += 1

    def publish_diagnostics(self) -> None:
        """Publish the trajectory's status on /diagnostics: samples and drops."""
        if self.drops.counts:
            level, message = diagnostics.WARN, "ticks dropped"
        else:
            level, message = diagnostics.OK, "publishing" if self.samples else "waiting"
        values = {
            "mode": self.parameters.values["mode"],
            "samples": self.samples,
            "duration_s": self.duration_s,
            **self.drops.by_reason(),
            **self.drops.by_topic(),
        }
        stamp = self._last_ns if self._lockstep else None
        diagnostics.publish(self, self._diagnostics_pub, level, message, values, stamp_ns=stamp)

    def _on_clock(self, data: bytes) -> None:
        time_ns = messages.read_clock(data)
        if isinstance(time_ns, messages.MessageFault):
            self.drops.drop(messages.CLOCK, time_ns)
            return
        verdict = self._gate.judge(time_ns)
        if not verdict.accepted:
            self.drops.drop(messages.CLOCK, verdict)
            return
        if verdict is StampVerdict.RESYNC:
            self.get_logger().warn(
                f"lockstep: the clock moved to t={time_ns / messages.NS_PER_S:.6f} s, away "
                "from the current step: following it"
            )
        self._last_ns = time_ns
        self._publish(time_ns, time_ns)

    def _on_timer(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if self._start_ns is None or now_ns < self._start_ns:
            self._start_ns = now_ns
        self._publish(now_ns, now_ns - self._start_ns)


USAGE = node_usage(
    "trajectory",
    __doc__,
    publishes=[topic(messages.REFERENCE_RAW, "the reference at t_k"), topic(messages.DIAGNOSTICS)],
    subscribes=[topic(messages.CLOCK, "lockstep: one sample per tick")],
)


def main(args: Sequence[str] | None = None) -> int:
    """The ``trajectory`` executable."""
    return run_node(TrajectoryNode, USAGE, args)


if __name__ == "__main__":
    sys.exit(main())
