"""The plant node: the simulated two-mass plant, its sensor and (in lockstep) sim time.

Lockstep: the plant owns sim time. At t_k = k * control period (integer ns) it publishes
the measured state of m1 (sensor model applied) and then /clock; it waits for the effort
stamped t_k, publishes the exact truth of both masses with that effort, and only then
integrates to t_k+1 (exact zero-order hold). If the effort has not come within
``step_timeout_s`` (wall time) it warns, re-sends the same state and keeps waiting.
Realtime: a wall-clock timer at the control period applies the latest effort; an effort
stamped more than ``step_timeout_s`` before the node's clock, or more than one period
after it, counts as none (zero force). The state is stamped with the time the timer
scheduled the tick for; a tick after skipped periods integrates the periods that passed
(counted in the diagnostics' ``skipped_periods``), up to ``step_timeout_s``; a longer gap
is a clock jump, and is not integrated.
In realtime the plant also measures the loop's lateness: each effort's arrival less the
stamp of the state it answers (``core.lateness``), p50 / p99 / max over the efforts since
the last status, in its diagnostics.
Efforts are clamped to +-umax_n (the plant's own actuator limit); non-finite,
out-of-range, mis-named, stale, early and off-step ones are dropped and counted.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType, JumpThreshold, TimeJump
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from shaped_control.config import RosArguments, resolve_ros_arguments
from shaped_control.core.errors import ConfigError
from shaped_control.core.freshness import StampVerdict, Window, classify_step
from shaped_control.core.imu import Accelerometer
from shaped_control.core.lateness import Lateness
from shaped_control.core.parameters import NodeValues, TimeModel
from shaped_control.core.plant import Sensor, TwoMassPlant, actuate
from shaped_control.core.scenario import (
    build_imu,
    build_plant,
    build_sensor,
    fixed_steps,
    is_settled,
    period_ns,
)
from shaped_control.nodes import diagnostics, messages
from shaped_control.nodes.params import NodeParameters
from shaped_control.nodes.qos import CHAIN_QOS, DIAGNOSTICS_QOS
from shaped_control.nodes.spin import run_node
from shaped_control.nodes.usage import node_usage, topic

#: Wall-clock period of the diagnostics (s).
DIAGNOSTICS_PERIOD_S = 1.0
#: Wall-clock period of the lockstep watchdog: start when ready, warn on a late effort (s).
WATCHDOG_PERIOD_S = 0.05
#: Wall-clock period (s) of the log line that says what a plant started alone waits for.
WAITING_LOG_PERIOD_S = 5.0


def _build(values: NodeValues) -> tuple[TwoMassPlant, Sensor, int]:
    """Plant model, sensor and period (ns) of the plant's values; raises ConfigError."""
    dt_s = values["control_period_s"]
    model = TwoMassPlant(build_plant(values), dt_s, int(values["substeps"]))
    return model, Sensor(build_sensor(values)), period_ns(dt_s)


class PlantNode(Node):
    """Simulated two-mass plant with its sensor; the clock of the graph in lockstep.

    ``autostart``: in lockstep, start stepping once a controller and a subscriber of the
    measured state are there (the composed graph starts it itself when all are matched).
    ``record_history``: keep (t_k, state, effort applied, effort commanded) of every step
    in ``history``. ``end_rule``: (steps done, state) -> whether the run is over, the rule
    of the composed graph (``Scenario.is_complete``) for a plant run as its own process;
    None: the plant ends after ``duration_s`` only (the composed graph applies the rule).
    """

    def __init__(
        self,
        node_name: str = "plant",
        *,
        autostart: bool = True,
        record_history: bool = False,
        end_rule: Callable[[int, tuple[float, ...]], bool] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(node_name, **kwargs)
        self._end_rule = end_rule
        self.parameters = NodeParameters(self, "plant", _build, self._apply)
        values = self.parameters.values
        self.model, self.sensor, self.period_ns = _build(values)
        #: The state (x1, v1, x2, v2) in plain floats: the node steps it once a step
        self.state: tuple[float, ...] = tuple(
            self.model.initial_state(values["initial_position_m"]).tolist()
        )
        self.umax_n = values["umax_n"]
        self.step_index = 0
        self.n_steps = fixed_steps(values["duration_s"], values["control_period_s"])
        self.started = False
        self.done = False
        self.history: list[tuple[float, ...]] | None = [] if record_history else None
        self.drops = diagnostics.DropCounter(self.get_logger())
        self.clamped_steps = 0
        self._clamped_reported = 0  # clamped_steps at the last status
        self.step_timeouts = 0
        self.skipped_periods = 0  # realtime: control periods the timer gave no tick
        #: Called after every step (the composed graph looks at its end rule there)
        self.on_step: Callable[[], None] | None = None
        self._autostart = autostart
        self._measured = (0.0, 0.0)
        self._waiting_since = 0.0  # wall time the current step's state went out first
        self._sent_wall = 0.0  # ... and last
        self._effort_n = 0.0
        self._effort_ns = -1  # realtime: stamp of the effort held (-1: none)
        self._effort_wall = -math.inf
        self._rate = diagnostics.RateMeter()
        #: Realtime: the efforts' lateness, room for two status periods' worth
        self._lateness = Lateness(
            2 * max(1, round(DIAGNOSTICS_PERIOD_S * messages.NS_PER_S / self.period_ns)),
            self.period_ns,
        )
        self._tick_ns: int | None = None  # realtime: the time the plant has integrated to
        self._waiting_logged = -math.inf  # wall time of the last "waiting for" log line
        self._lockstep = self.parameters.mode is TimeModel.LOCKSTEP
        self._measured_writer = messages.MeasuredWriter()
        self._truth_writer = messages.TruthWriter()
        self._clock_writer = messages.ClockWriter()
        self._create_endpoints(values)

    def _create_endpoints(self, values: NodeValues) -> None:
        """Publishers, the effort's subscription and the timers (lockstep or realtime)."""
        self._measured_pub = self.create_publisher(JointState, messages.MEASURED, CHAIN_QOS)
        self._truth_pub = self.create_publisher(JointState, messages.TRUTH, CHAIN_QOS)
        # lockstep, once a step: the bytes of the state, through rclpy's lowest layer
        self._send_measured = messages.raw_publish(self._measured_pub)
        self._send_truth = messages.raw_publish(self._truth_pub)
        self._diagnostics_pub = self.create_publisher(
            DiagnosticArray, messages.DIAGNOSTICS, DIAGNOSTICS_QOS
        )
        imu = build_imu(values)
        #: The accelerometer on the tool and its publisher (None: no accelerometer).
        self._imu: tuple[Accelerometer, messages.ImuWriter, Any] | None = None
        if imu.imu_enabled:
            self._imu = (
                Accelerometer(imu, build_plant(values)),
                messages.ImuWriter(imu.imu_noise_m_s2),
                self.create_publisher(Imu, messages.IMU, CHAIN_QOS),
            )
        self._effort_sub = self.create_subscription(
            JointState, messages.EFFORT, self._on_effort, CHAIN_QOS, raw=True
        )
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        if self._lockstep:  # the plant owns sim time: its own clock is not used
            self._clock_pub = self.create_publisher(Clock, messages.CLOCK, CHAIN_QOS)
            self._send_clock = messages.raw_publish(self._clock_pub)
            self.create_timer(WATCHDOG_PERIOD_S, self._on_watchdog, clock=steady)
        else:
            self._tick_timer = self.create_timer(values["control_period_s"], self._on_tick)
            self._jump_handle = self.get_clock().create_jump_callback(
                JumpThreshold(
                    min_forward=Duration(seconds=values["step_timeout_s"]),
                    min_backward=Duration(nanoseconds=-1),
                ),
                post_callback=self._on_clock_jump,
            )
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=steady)

    @property
    def time_ns(self) -> int:
        """Sim time of the current state (ns)."""
        return self.step_index * self.period_ns

    @property
    def settled(self) -> bool:
        """Whether both masses are at rest with the spring between them relaxed."""
        return bool(is_settled(self.state))

    def missing(self) -> list[str]:
        """Lockstep: what the plant still waits for before its first step (empty: ready)."""
        missing = []
        if self._effort_sub.get_publisher_count() == 0:
            missing.append(f"a publisher of {messages.EFFORT} (the controller)")
        if self._measured_pub.get_subscription_count() == 0:
            missing.append(f"a subscriber of {messages.MEASURED} (the controller)")
        if self._clock_pub.get_subscription_count() == 0:
            missing.append(f"a subscriber of {messages.CLOCK} (the trajectory node)")
        return missing

    def _log_waiting(self, what: str) -> None:
        """Say what the plant waits for, at most every WAITING_LOG_PERIOD_S."""
        now = time.monotonic()
        if now - self._waiting_logged >= WAITING_LOG_PERIOD_S:
            self._waiting_logged = now
            self.get_logger().info(what)

    def start(self) -> None:
        """Lockstep: publish the first state; each effort then advances one step."""
        if not self.started:
            self.started = True
            self._rate.read_hz()
            self._publish_state()

    def stop(self) -> None:
        """Stop stepping (the graph ends the run)."""
        self.done = True

    def _apply(self, values: NodeValues, changed: frozenset[str]) -> None:
        """Only step_timeout_s may change at runtime; it is read where it is used."""

    def _publish_state(self) -> None:
        """Lockstep: measure X_k, publish it and t_k, and wait for the effort."""
        self._measured = self.sensor.measure_one(self.state)
        if self._imu is not None:
            self._publish_imu(self.time_ns)
        self._waiting_since = time.monotonic()
        self._send_state()

    def _publish_imu(self, time_ns: int) -> None:
        """Publish the accelerometer's reading of the current state at ``time_ns``."""
        assert self._imu is not None
        accelerometer, writer, publisher = self._imu
        publisher.publish(writer.fill(time_ns, float(accelerometer.measure(self.state))))

    def _send_state(self) -> None:
        time_ns = self.time_ns
        self._send_measured(self._measured_writer.fill(time_ns, self._measured))
        self._send_clock(self._clock_writer.fill(time_ns))
        self._sent_wall = time.monotonic()

    def _on_effort(self, data: bytes) -> None:
        read = messages.read_effort(data)
        if isinstance(read, messages.MessageFault):
            self.drops.drop(messages.EFFORT, read)
            return
        stamp, (effort,) = read
        if not self._lockstep:
            now_ns = self.get_clock().now().nanoseconds
            if self._tick_ns is not None:
                self._lateness.arrived(stamp, now_ns, self._tick_ns)
            verdict = self._window_rule().judge(stamp, now_ns)
            if verdict is not StampVerdict.FRESH:
                self.drops.drop(messages.EFFORT, verdict)
            elif stamp >= self._effort_ns:
                self._effort_n, self._effort_ns = effort, stamp
                self._effort_wall = time.monotonic()
            return
        if self.done:
            return  # the run is over: an answer still in flight is no fault
        time_ns = self.step_index * self.period_ns
        if stamp != time_ns or not self.started:  # else the usual case: the state's effort
            verdict = self._effort_verdict(stamp)
            if verdict is not StampVerdict.FRESH:
                self.drops.drop(messages.EFFORT, verdict)
                return
        self._advance(time_ns, effort)
        if not self.done:
            self._publish_state()

    def _effort_verdict(self, stamp: int) -> StampVerdict:
        """Lockstep: FRESH for the effort of the state that is out, else why it is refused.

        The plant's current step is the one whose effort it applied last; the effort it
        takes is the next step's. Another effort of the applied step (a repeat), and any
        effort before the first state went out, is STALE.
        """
        verdict = classify_step(stamp, self.time_ns - self.period_ns, self.period_ns)
        if verdict is StampVerdict.REPEAT or (verdict is StampVerdict.FRESH and not self.started):
            return StampVerdict.STALE
        return verdict

    def _window_rule(self) -> Window:
        """Realtime freshness of an effort: at most step_timeout_s old, one period ahead."""
        max_age_ns = round(self.parameters.values["step_timeout_s"] * messages.NS_PER_S)
        return Window(max_age_ns, self.period_ns)

    def _on_clock_jump(self, jump: TimeJump) -> None:
        """Realtime: after a jump of the node's clock no effort is fresh; say so."""
        self._effort_n, self._effort_ns, self._effort_wall = 0.0, -1, -math.inf
        self._tick_ns = None  # the physics does not integrate the jump
        self.get_logger().warn(
            f"the clock jumped by {jump.delta.nanoseconds / messages.NS_PER_S:+.6f} s: "
            "effort voided (zero force until a fresh one comes), no time integrated"
        )

    def _advance(self, time_ns: int, effort_n: float, periods: int = 1) -> None:
        """Apply ``effort_n`` (clamped) from ``time_ns`` for ``periods`` control periods."""
        applied, clamped = actuate(effort_n, self.umax_n)
        self.clamped_steps += clamped
        state = self.state
        self._send_truth(self._truth_writer.fill(time_ns, state, applied))
        if self.history is not None:
            self.history.append((time_ns, *state, applied, effort_n))
        for _ in range(periods):
            state = self.model.step_one(state, applied)
        self.state = state
        self.step_index += periods
        self._rate.tick()
        rule = self._end_rule
        if (self.n_steps and self.step_index >= self.n_steps) or (
            rule is not None and rule(self.step_index, state)
        ):
            self.done = True
            if rule is not None:  # a plant of its own: its log says where the run ended
                self.get_logger().info(
                    f"the run is over: {self.step_index} steps to "
                    f"t={(self.step_index - 1) * self.period_ns / messages.NS_PER_S:.3f} s"
                )
        if self.on_step is not None:
            self.on_step()

    def _on_watchdog(self) -> None:
        """Lockstep: start when ready; warn and re-send the state when the effort is late."""
        if not self.started:
            if self._autostart:
                missing = self.missing()
                if not missing:
                    self.start()
                else:
                    self._log_waiting(
                        "lockstep: waiting for " + ", ".join(missing) + " before the first step"
                    )
            return
        now = time.monotonic()
        if not self.done and now - self._sent_wall > self.parameters.values["step_timeout_s"]:
            self.step_timeouts += 1
            count = self.step_timeouts
            if count & (count - 1) == 0:  # the 1st, 2nd, 4th, 8th ...: a log that stays short
                self.get_logger().warn(
                    f"no effort for t={self.time_ns / messages.NS_PER_S:.6f} s after "
                    f"{now - self._waiting_since:.2f} s (step_timeout_s): waiting, state "
                    f"re-sent ({count} time-outs so far; logged at powers of two)"
                )
            self._send_state()

    def _on_tick(self) -> None:
        """Realtime: measure and publish the state at the tick's time, then integrate on.

        The tick's time is the one the timer scheduled it for, not the wall time it ran
        at: the stamp is on the grid of control periods. A timer that skipped periods (a
        busy executor, the CPU given to another process) does not stop the physics: the
        plant integrates every period since the last tick's time with the effort it held,
        and counts the periods that had no tick of their own in ``skipped_periods``. A gap
        beyond step_timeout_s, or a clock that went back, is a jump: the count starts
        again at the tick, with one period.
        """
        if self.done:
            return
        now_ns = self.get_clock().now().nanoseconds
        until_next_ns = self._tick_timer.time_until_next_call()  # the timer has been called
        scheduled_ns = now_ns if until_next_ns is None else min(
            now_ns, now_ns + until_next_ns - self.period_ns
        )  # fmt: skip
        window = self._window_rule()
        elapsed = None if self._tick_ns is None else scheduled_ns - self._tick_ns
        if elapsed is None or not 0 < elapsed <= window.max_age_ns:
            tick_ns, periods = scheduled_ns, 1
        else:  # on the grid of the first tick: whole periods, read jitter rounded off
            periods = max(1, round(elapsed / self.period_ns))
            if self._tick_ns + periods * self.period_ns > now_ns:  # never a time to come
                periods = (now_ns - self._tick_ns) // self.period_ns
                if periods < 1:
                    return  # a timer event queued within the period of the last tick
            tick_ns = self._tick_ns + periods * self.period_ns
            self.skipped_periods += periods - 1
        self._tick_ns = tick_ns
        fresh = self._effort_ns >= 0 and window.judge(self._effort_ns, now_ns) is StampVerdict.FRESH
        effort = self._effort_n if fresh else 0.0
        self.step_timeouts += not fresh and self.step_index > 0
        measured = self.sensor.measure_one(self.state)
        self._measured_pub.publish(self._measured_writer.fill(tick_ns, measured))
        if self._imu is not None:
            self._publish_imu(tick_ns)
        self._advance(tick_ns, effort, periods)

    def publish_diagnostics(self) -> None:
        """Publish the plant's status on /diagnostics and start a new rate window."""
        if not self._lockstep and not self.done:
            age_s = time.monotonic() - self._effort_wall
            if age_s > self.parameters.values["step_timeout_s"]:
                since = "yet" if math.isinf(age_s) else f"for {age_s:.1f} s"
                self._log_waiting(
                    f"realtime: no effort on {messages.EFFORT} {since} (is a controller "
                    "running?): the plant applies zero force"
                )
        drops = self.drops.by_reason()
        fresh = self.drops.new_since_status() + self.clamped_steps - self._clamped_reported
        self._clamped_reported = self.clamped_steps
        waiting = (
            self._lockstep
            and self.started
            and not self.done
            and time.monotonic() - self._waiting_since > self.parameters.values["step_timeout_s"]
        )
        if waiting:
            level, message = diagnostics.WARN, "waiting for the effort (step_timeout_s)"
        elif fresh:
            level, message = diagnostics.WARN, "efforts dropped or clamped"
        else:
            level, message = diagnostics.OK, "running" if not self.done else "done"
        values = {
            "mode": self.parameters.values["mode"],
            "steps": self.step_index,
            "sim_time_s": self.time_ns / messages.NS_PER_S,
            "x1_m": float(self.state[0]),
            "x2_m": float(self.state[2]),
            "umax_n": self.umax_n,
            "clamped_steps": self.clamped_steps,
            "step_timeouts": self.step_timeouts,
            "skipped_periods": self.skipped_periods,
            **drops,
            **self.drops.by_topic(),
            "loop_rate_hz": self._rate.read_hz(),
        }
        if not self._lockstep:  # lockstep has no wall time: no lateness
            values.update(self._lateness.summary_us())
        stamp = self.time_ns if self._lockstep else None
        diagnostics.publish(self, self._diagnostics_pub, level, message, values, stamp_ns=stamp)


USAGE = node_usage(
    "plant",
    __doc__,
    publishes=[
        topic(messages.MEASURED, "m1 as the sensor reports it"),
        topic(messages.TRUTH, "m1 and m2, exact (analysis only)"),
        topic(messages.CLOCK, "lockstep: sim time, reliable: every tick is a step"),
        topic(messages.IMU, "with imu_enabled: the tool's acceleration (commissioning)"),
        topic(messages.DIAGNOSTICS),
    ],
    subscribes=[topic(messages.EFFORT)],
)


def _run_end_rule(arguments: RosArguments) -> dict[str, Any]:
    """The composed graph's end rule for the run that the plant's ROS arguments describe.

    The launch files give every node the same params file, so the plant knows the whole
    scenario (the trajectory's and the shaper's end) as the graph would. If the arguments
    do not make a valid run, the plant ends after ``duration_s`` only.
    """
    try:
        scenario = resolve_ros_arguments(arguments).scenario
    except ConfigError:
        return {}
    return {"end_rule": scenario.is_complete}


def _over(node: PlantNode) -> bool:
    """A lockstep plant of its own ends its process with the run (a realtime one waits)."""
    return node.done and node.parameters.mode is TimeModel.LOCKSTEP


def main(args: Sequence[str] | None = None) -> int:
    """The ``plant`` executable: in lockstep it exits when the run is over (see ``end_rule``)."""
    return run_node(PlantNode, USAGE, args, options=_run_end_rule, done=_over)


if __name__ == "__main__":
    sys.exit(main())
