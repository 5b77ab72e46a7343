"""The controller node: PID or SMC on /reference/shaped and /plant/measured, to /plant/effort.

It never sees mass 2: only the measured state of m1. Lockstep: when the shaped reference
and the measured state of the same t_k have both arrived, it steps once and publishes
the effort stamped t_k; a re-sent state (same stamp) is answered with the same effort.
States are judged by the step gate (core/freshness): only the next step of the grid or a
repeat is taken; a reference is kept only for the current or the next step.
Realtime: the controller steps on the latest values over the time that really passed
since the last step, at each fresh measured state (``trigger: measured``, the default:
one effort per plant tick, so two timers never drift in phase) or at each tick of its
own wall-clock timer at the control period (``trigger: timer``); with the measured
trigger the timer steps only when no state was answered since its last tick, so the plant
gets an effort every period even when states come late. Either way the timer commands
zero effort while the state or the reference is not fresh: older than ``timeout_s`` or
more than one control period ahead of the node's clock. A jump of the
node's clock resets the inputs and the state.
Non-finite, out-of-range, mis-named, malformed, stale, early and off-step messages are
dropped and counted per topic and reason.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType, JumpThreshold, TimeJump
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from shaped_control.core.controllers import make_controller
from shaped_control.core.freshness import StampVerdict, StepGate, Window, classify_step
from shaped_control.core.parameters import NodeValues, TimeModel
from shaped_control.core.scenario import build_controller, period_ns
from shaped_control.nodes import diagnostics, messages
from shaped_control.nodes.params import NodeParameters
from shaped_control.nodes.qos import CHAIN_QOS, DIAGNOSTICS_QOS
from shaped_control.nodes.spin import run_node
from shaped_control.nodes.usage import node_usage, topic

#: Wall-clock period of the diagnostics (s).
DIAGNOSTICS_PERIOD_S = 1.0
#: Wall-clock period (s) of the log line that says which inputs have not come yet.
WAITING_LOG_PERIOD_S = 5.0
#: Lockstep: references kept while their state has not come (the current and next step).
PENDING_REFERENCES = 4


@dataclass
class _Window:
    """What happened over one diagnostics period."""

    steps: int = 0
    saturated: int = 0
    error_sq_m2: float = 0.0  # sum of squared tracking errors
    zero_effort: int = 0


class _Input:
    """The latest accepted sample of one input topic and its stamp (ns)."""

    def __init__(self) -> None:
        self.sample: tuple[float, ...] | None = None
        self.stamp_ns = -1


class ControllerNode(Node):
    """Feedback on the measured mass, tracking the shaped reference.

    ``record_history``: keep (t_k, command before the clamp) of every saturated step in
    ``history`` (the composed graph's result; a bag has them on /controller/saturation).
    """

    def __init__(
        self, node_name: str = "controller", *, record_history: bool = False, **kwargs: Any
    ) -> None:
        super().__init__(node_name, **kwargs)
        self.parameters = NodeParameters(self, "controller", build_controller, self._apply)
        values = self.parameters.values
        self.controller = make_controller(build_controller(values), values["control_period_s"])
        self.drops = diagnostics.DropCounter(self.get_logger())
        self._reference = _Input()
        self._measured = _Input()
        self._answered_ns = -1
        self._references: dict[int, tuple[float, ...]] = {}  # lockstep: t_k -> reference
        self._gate = StepGate(period_ns(values["control_period_s"]))
        self._stepped_ns = -1  # realtime: node time of the last control step (-1: none)
        self._effort_n = 0.0
        self._command_n = 0.0
        self._saturated = False
        #: With ``record_history``: (t_k, command before the clamp) of each saturated step.
        self.history: list[tuple[int, float]] | None = [] if record_history else None
        self.steps = 0
        self.saturated_steps = 0
        self.zero_effort_steps = 0
        self._timed_out = False
        self._window = _Window()
        self._last_error_m = 0.0
        self._waiting_logged = -math.inf  # wall time of the last "waiting for" log line
        self._rate = diagnostics.RateMeter()
        self._lockstep = self.parameters.mode is TimeModel.LOCKSTEP
        #: Realtime: the measured states drive the steps (else the timer does)
        self._by_measured = values["trigger"] == "measured"
        self._answered_since_tick = False  # realtime: a state was answered since the last tick
        self._create_endpoints(values)

    def _create_endpoints(self, values: NodeValues) -> None:
        """Publishers, subscriptions, timers and (realtime) the clock-jump callback."""
        self._writer = messages.EffortWriter()
        self._effort_pub = self.create_publisher(JointState, messages.EFFORT, CHAIN_QOS)
        self._send_effort = messages.raw_publish(self._effort_pub)
        self._fill_effort = self._writer.fill
        self._saturation_writer = messages.EffortWriter()
        self._saturation_pub = self.create_publisher(JointState, messages.SATURATION, CHAIN_QOS)
        self._diagnostics_pub = self.create_publisher(
            DiagnosticArray, messages.DIAGNOSTICS, DIAGNOSTICS_QOS
        )
        self.create_subscription(
            JointTrajectory, messages.REFERENCE_SHAPED, self._on_reference, CHAIN_QOS, raw=True
        )
        self.create_subscription(
            JointState, messages.MEASURED, self._on_measured, CHAIN_QOS, raw=True
        )
        if not self._lockstep:  # lockstep: the stamps are the time; the node's clock is unused
            self.create_timer(values["control_period_s"], self._on_timer)
            self._jump_handle = self.get_clock().create_jump_callback(
                JumpThreshold(
                    min_forward=Duration(nanoseconds=self.timeout_ns),
                    min_backward=Duration(nanoseconds=-1),
                ),
                post_callback=self._on_clock_jump,
            )
        self.create_timer(
            DIAGNOSTICS_PERIOD_S,
            self.publish_diagnostics,
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )

    @property
    def timeout_ns(self) -> int:
        """Realtime: inputs older than this are stale (ns)."""
        return round(self.parameters.values["timeout_s"] * messages.NS_PER_S)

    def _apply(self, values: NodeValues, changed: frozenset[str]) -> None:
        self.controller.update(build_controller(values))
        self.get_logger().info(f"controller changed: {', '.join(sorted(changed))}")

    def _on_reference(self, data: bytes) -> None:
        read = messages.read_reference(data)
        if isinstance(read, messages.MessageFault):
            self.drops.drop(messages.REFERENCE_SHAPED, read)
            return
        stamp, sample = read
        if self._lockstep:
            self._pend_reference(stamp, sample)
            self._step_if_complete()
        else:
            self._accept_latest(messages.REFERENCE_SHAPED, self._reference, sample, stamp)

    def _on_measured(self, data: bytes) -> None:
        read = messages.read_measured(data)
        if isinstance(read, messages.MessageFault):
            self.drops.drop(messages.MEASURED, read)
            return
        stamp, sample = read
        if not self._lockstep:
            accepted = self._accept_latest(messages.MEASURED, self._measured, sample, stamp)
            if accepted and self._by_measured:
                now_ns = self.get_clock().now().nanoseconds
                if self._fresh(now_ns):  # else the timer commands zero effort
                    self._step_realtime(now_ns)
            return
        verdict = self._gate.judge(stamp)
        if verdict is StampVerdict.REPEAT:
            if stamp == self._answered_ns:
                self._publish_effort(stamp)  # the plant re-sent the state: answer it again
            return
        if not verdict.accepted:
            self.drops.drop(messages.MEASURED, verdict)
            return
        if verdict is StampVerdict.RESYNC:
            self._resynchronise(stamp)
        self._measured.sample, self._measured.stamp_ns = sample, stamp
        self._step_if_complete()

    def _accept_latest(
        self, topic: str, target: _Input, sample: tuple[float, ...], stamp: int
    ) -> bool:
        """Realtime: keep ``sample`` if the window admits it over the one kept (True)."""
        kept = target.stamp_ns if target.sample is not None else None
        verdict = self._window_rule().admit(stamp, kept, self.get_clock().now().nanoseconds)
        if verdict is StampVerdict.FRESH:
            target.sample, target.stamp_ns = sample, stamp
            return True
        self.drops.drop(topic, verdict)
        return False

    def _window_rule(self) -> Window:
        """Realtime freshness: at most timeout_s old, at most one control period ahead."""
        return Window(self.timeout_ns, period_ns(self.controller.dt_s))

    def _pend_reference(self, stamp: int, sample: tuple[float, ...]) -> None:
        """Lockstep: keep a reference of a step not answered yet, up to the gate's next step.

        Judged against the step last answered (its repeat is already used, anything behind
        it is stale), then against the gate's current step (beyond the next is ahead).
        """
        period = self._gate.period_ns
        verdict = classify_step(stamp, self._answered_ns, period)
        if verdict is StampVerdict.REPEAT:
            return  # the shaper answered a re-sent step: already used
        if verdict is not StampVerdict.OFF_STEP and verdict is not StampVerdict.STALE:
            verdict = classify_step(stamp, self._gate.current_ns, period)
            if verdict is not StampVerdict.AHEAD:
                self._references[stamp] = sample
                while len(self._references) > PENDING_REFERENCES:
                    del self._references[min(self._references)]
                return
        self.drops.drop(messages.REFERENCE_SHAPED, verdict)

    def _resynchronise(self, stamp: int) -> None:
        """Lockstep: the plant's time moved (a restart, a lost step): start afresh there."""
        self.get_logger().warn(
            f"lockstep: the state's time moved to t={stamp / messages.NS_PER_S:.6f} s, away "
            "from the current step: controller state reset, following the new time"
        )
        self.controller.reset()
        self._answered_ns = -1
        self._references = {t: r for t, r in self._references.items() if t >= stamp}

    def _step_if_complete(self) -> None:
        """Lockstep: step once the state and the reference of the same t_k are in."""
        stamp = self._measured.stamp_ns
        reference = self._references.get(stamp)
        if reference is None or self._measured.sample is None or stamp <= self._answered_ns:
            return
        self._reference.sample, self._reference.stamp_ns = reference, stamp
        self._control()
        self._answered_ns = stamp
        references = self._references
        for used in [t for t in references if t <= stamp]:  # usually the one just used
            del references[used]
        self._publish_effort(stamp)

    def _on_clock_jump(self, jump: TimeJump) -> None:
        """Realtime: a jump of the node's clock (sim time) voids the inputs and the state."""
        delta_s = jump.delta.nanoseconds / messages.NS_PER_S
        self.get_logger().warn(
            f"the clock jumped by {delta_s:+.6f} s: inputs and controller state reset "
            "(zero effort until fresh inputs come)"
        )
        self._reference, self._measured = _Input(), _Input()
        self._stepped_ns = -1
        self.controller.reset()

    def _fresh(self, now_ns: int) -> bool:
        """Realtime: whether both inputs are fresh at ``now_ns`` on the node's clock."""
        window = self._window_rule()
        return all(
            i.sample is not None and window.judge(i.stamp_ns, now_ns) is StampVerdict.FRESH
            for i in (self._reference, self._measured)
        )

    def _step_realtime(self, now_ns: int) -> None:
        """Realtime: one control step on the latest (fresh) inputs, its effort published."""
        self._answered_since_tick = True
        self._set_timed_out(False)
        self._control(self._step_dt_s(now_ns))
        self._publish_effort(self._measured.stamp_ns)

    def _on_timer(self) -> None:
        """Realtime: step on the latest inputs, or command zero if one is too old.

        With ``trigger: measured`` a tick steps only if no state was answered since the
        last tick (a late or refused state): the plant then still gets an effort every
        period, never one held from long ago.
        """
        now_ns = self.get_clock().now().nanoseconds
        answered, self._answered_since_tick = self._answered_since_tick, False
        if self._fresh(now_ns):
            if not (self._by_measured and answered):
                self._step_realtime(now_ns)
                self._answered_since_tick = False  # the timer's step answers no new state
        else:
            self._set_timed_out(True)
            self._stepped_ns = -1  # the outage is not integrated: the next step is a first
            self._effort_n = 0.0
            self.zero_effort_steps += 1
            self._window.zero_effort += 1
            self._publish_effort(now_ns)

    def _step_dt_s(self, now_ns: int) -> float:
        """Realtime: the dt (s) of the control step at ``now_ns``, on the node's clock.

        The time since the last control step, bounded to (0, max(timeout_s, period)]. The
        first step (also the first after a time-out) and a clock that went back take the
        nominal period: no time since a step is known. A longer gap (a stalled executor)
        counts as the bound: inputs older than timeout_s are stale, so the controller never
        integrates an error over more time than it trusts one sample for.
        """
        last_ns, self._stepped_ns = self._stepped_ns, now_ns
        elapsed_ns = now_ns - last_ns
        nominal_s = self.controller.dt_s
        if last_ns < 0 or elapsed_ns <= 0:
            return nominal_s
        longest_s = max(self.parameters.values["timeout_s"], nominal_s)
        return min(elapsed_ns / messages.NS_PER_S, longest_s)

    def _set_timed_out(self, timed_out: bool) -> None:
        if timed_out and not self._timed_out:
            self.get_logger().warn(
                f"state or reference older than timeout_s={self.parameters.values['timeout_s']}"
                " s: commanding zero effort"
            )
        elif self._timed_out and not timed_out:
            self.get_logger().info("state and reference are fresh again: control resumed")
        self._timed_out = timed_out

    def _control(self, dt_s: float | None = None) -> None:
        """One control step on the stored inputs, ``dt_s`` after the last (None: nominal)."""
        reference, measured = self._reference.sample, self._measured.sample
        self._effort_n = float(self.controller.step(reference, measured, dt_s))
        saturated = self._saturated = bool(self.controller.saturated)
        self._command_n = float(self.controller.command)
        error = float(reference[0] - measured[0])
        self.steps += 1
        self.saturated_steps += saturated
        self._last_error_m = error
        window = self._window
        window.steps += 1
        window.saturated += saturated
        window.error_sq_m2 += error * error
        self._rate.tick()

    def _publish_effort(self, stamp_ns: int) -> None:
        self._send_effort(self._fill_effort(stamp_ns, self._effort_n))
        if self._saturated:  # the rare step: what the law asked for beyond the limit
            self._saturation_pub.publish(self._saturation_writer.fill(stamp_ns, self._command_n))
            if self.history is not None:
                self.history.append((stamp_ns, self._command_n))

    def waiting_for(self) -> list[str]:
        """The inputs that have not arrived once yet (empty once both have)."""
        waiting = []
        if self._reference.sample is None:
            waiting.append(f"{messages.REFERENCE_SHAPED} (from the shaper)")
        if self._measured.sample is None:
            waiting.append(f"{messages.MEASURED} (from the plant)")
        return waiting

    def _log_waiting(self) -> None:
        """Say which inputs have not come yet, at most every WAITING_LOG_PERIOD_S."""
        waiting = self.waiting_for()
        now = time.monotonic()
        if waiting and now - self._waiting_logged >= WAITING_LOG_PERIOD_S:
            self._waiting_logged = now
            self.get_logger().info("waiting for " + " and ".join(waiting) + ": no effort yet")

    def publish_diagnostics(self) -> None:
        """Publish the controller's status on /diagnostics and start a new window."""
        self._log_waiting()
        window = self._window
        steps = window.steps
        saturated_fraction = window.saturated / steps if steps else 0.0
        rms_error = (window.error_sq_m2 / steps) ** 0.5 if steps else 0.0
        drops = self.drops.by_reason()
        if self._timed_out or window.zero_effort:
            level, message = diagnostics.ERROR, "inputs timed out: zero effort commanded"
        elif self.drops.new_since_status():
            level, message = diagnostics.WARN, "messages dropped"
        elif window.saturated:
            level, message = diagnostics.WARN, "effort saturated"
        else:
            level, message = diagnostics.OK, "tracking"
        values = {
            "mode": self.parameters.values["mode"],
            "type": self.parameters.values["type"],
            "steps": self.steps,
            "effort_n": self._effort_n,
            "umax_n": self.controller.umax_n,
            "saturated_fraction": saturated_fraction,
            "saturated_steps": self.saturated_steps,
            "tracking_error_m": self._last_error_m,
            "tracking_error_rms_m": rms_error,
            "zero_effort_steps": self.zero_effort_steps,
            **drops,
            **self.drops.by_topic(),
            "loop_rate_hz": self._rate.read_hz(),
        }
        stamp = self._answered_ns if self._lockstep else None
        diagnostics.publish(self, self._diagnostics_pub, level, message, values, stamp_ns=stamp)
        self._window = _Window()


USAGE = node_usage(
    "controller",
    __doc__,
    publishes=[
        topic(messages.EFFORT, "the force on m1 (N), stamped with the state it answers"),
        topic(messages.SATURATION, "at each clamped step: the command before the clamp (N)"),
        topic(messages.DIAGNOSTICS),
    ],
    subscribes=[topic(messages.REFERENCE_SHAPED), topic(messages.MEASURED)],
)


def main(args: Sequence[str] | None = None) -> int:
    """The ``controller`` executable."""
    return run_node(ControllerNode, USAGE, args)


if __name__ == "__main__":
    sys.exit(main())
