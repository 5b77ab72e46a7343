"""The trajectory node: publishes the ramp-wait-return reference on /reference/raw.

Lockstep: one reference sample per /clock tick, stamped with the tick, from a reliable
subscription of its own (the time source's /clock subscription is best effort, depth 1).
/clock is reliable, not ROS's best-effort clock QoS, because each tick is a step that
must be answered: ``ros2 topic echo /clock`` warns "A message was lost" when it cannot
keep up with a lockstep run (thousands of ticks per second); the loop loses none.
Ticks are judged by the step gate (core/freshness): the next step and a repeat (the plant
re-sending a step, answered again) are taken; a tick off the grid, ahead or behind is
refused, until the clock has really moved (a restarted plant, a looped replay).
Realtime: a wall-clock timer at the control period, time counted from the first tick; a
clock that goes back restarts the count.
The publisher keeps the last 10 s of samples for late joiners: a restarted shaper rebuilds
its history from them.

Move again: the service ~/move (std_srvs/srv/Trigger) starts the reference once more at
the next tick, once the current move is over (during one it is refused, with the time
left), so that a gain or a shaper changed at runtime can be watched acting:

  ros2 param set /controller kp 300
  ros2 service call /trajectory/move std_srvs/srv/Trigger

In the composed graph, give it --keep-running: the run ends with the first move otherwise.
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
from std_srvs.srv import Trigger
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
        self._send = messages.raw_publish(self._publisher)
        self._fill = self._writer.fill
        self.drops = DropCounter(self.get_logger())
        self.samples = 0
        #: Runs of the reference started: the first at start-up, one more per ~/move.
        self.moves = 1
        self._move_asked = False
        self._elapsed_ns = 0  # time into the current move at the last sample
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
        # where the current move's t=0 lies: lockstep, sim time 0 until ~/move; realtime, the
        # first tick (None: none yet)
        self._origin_ns: int | None = 0 if self._lockstep else None
        self.create_service(Trigger, "~/move", self._on_move)
        if self._lockstep:  # driven by /clock's stamps: the node's own clock is unused
            self.create_subscription(Clock, messages.CLOCK, self._on_clock, CHAIN_QOS, raw=True)
        else:
            self.create_timer(self.parameters.values["control_period_s"], self._on_timer)

    @property
    def duration_s(self) -> float:
        """Length of the reference (s)."""
        return self.trajectory.duration_s

    def _apply(self, values: NodeValues, changed: frozenset[str]) -> None:
        self.trajectory = build_trajectory(values)

    def _publish(self, time_ns: int) -> None:
        """Publish the sample of ``time_ns``: a move asked for, or a clock gone back, starts."""
        if self._move_asked:
            self._origin_ns, self._move_asked = time_ns, False
            self.moves += 1
        elif self._origin_ns is None or time_ns < self._origin_ns:
            self._origin_ns = 0 if self._lockstep else time_ns
        self._elapsed_ns = time_ns - self._origin_ns
        sample = self.trajectory.sample_one(self._elapsed_ns / messages.NS_PER_S)
        self._send(self._fill(time_ns, sample))
        self.samples += 1

    def _on_move(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """~/move: start the reference again at the next tick, unless a move is under way."""
        left_s = self.duration_s - self._elapsed_ns / messages.NS_PER_S
        response.success = self._move_asked or (self.samples > 0 and left_s <= 0.0)
        if self._move_asked:
            response.message = f"move {self.moves + 1} is asked for already: next tick"
        elif not self.samples:
            response.message = "no tick yet: the first move starts with the first tick"
        elif left_s > 0.0:
            response.message = f"move {self.moves} is under way: it ends in {left_s:.3f} s"
        else:
            self._move_asked = True
            response.message = f"move {self.moves + 1} starts at the next tick"
        return response

    def publish_diagnostics(self) -> None:
        """Publish the trajectory's status on /diagnostics: samples and drops."""
        if self.drops.counts:
            level, message = diagnostics.WARN, "ticks dropped"
        else:
            level, message = diagnostics.OK, "publishing" if self.samples else "waiting"
        values = {
            "mode": self.parameters.values["mode"],
            "samples": self.samples,
            "moves": self.moves,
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
        self._publish(time_ns)

    def _on_timer(self) -> None:
        self._publish(self.get_clock().now().nanoseconds)


USAGE = node_usage(
    "trajectory",
    __doc__,
    publishes=[topic(messages.REFERENCE_RAW, "the reference at t_k"), topic(messages.DIAGNOSTICS)],
    subscribes=[topic(messages.CLOCK, "lockstep: one sample per tick, reliable (see below)")],
)


def main(args: Sequence[str] | None = None) -> int:
    """The ``trajectory`` executable."""
    return run_node(TrajectoryNode, USAGE, args)


if __name__ == "__main__":
    sys.exit(main())
