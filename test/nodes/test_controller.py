"""The controller node in realtime integrates over the time that passed; drops are logged."""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable

import pytest
import rclpy
from node_helpers import WAIT_S
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_control.core.freshness import StampVerdict
from shaped_control.nodes import diagnostics
from shaped_control.nodes.controller import ControllerNode
from shaped_control.nodes.diagnostics import DROP_LOG_PERIOD_S, DropCounter
from shaped_control.nodes.messages import MessageFault, set_stamp, stamp_ns
from shaped_control.nodes.qos import CHAIN_QOS
from shaped_control.nodes.spin import make_executor

pytestmark = pytest.mark.ros

PERIOD_S = 0.02
#: A pure integrator far from every limit: the effort is the integral of e dt, e = 1 m.
INTEGRATOR = {
    "mode": "realtime",
    "control_period_s": PERIOD_S,
    "type": "pid",
    "kp": 0.0,
    "ki": 1.0,
    "kd": 0.0,
    "integral_limit_n": 1e6,
    "umax_n": 1e6,
    "timeout_s": 1.0,
}


def controller_node(**values: object) -> tuple[ControllerNode, Context]:
    """A ControllerNode with ``values`` as parameters, in a context of its own."""
    context = Context()
    overrides = [arg for name, value in values.items() for arg in ("-p", f"{name}:={value}")]
    rclpy.init(args=["test", "--ros-args", *overrides], context=context)
    try:
        return ControllerNode(context=context), context
    except BaseException:
        rclpy.try_shutdown(context=context)
        raise


def spin_until(executor, done: Callable[[], bool], what: str) -> None:
    """Spin until ``done()``: an event, however loaded the machine; WAIT_S bounds a hang."""
    deadline = time.monotonic() + WAIT_S
    while not done():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        executor.spin_once(timeout_sec=0.01)


def publish_inputs(node, now_ns: int) -> None:
    """A reference at 1 m and a state at rest, both stamped ``now_ns``: an error of 1 m."""
    reference = JointTrajectory(joint_names=["m1"])
    reference.points = [
        JointTrajectoryPoint(positions=[1.0], velocities=[0.0], accelerations=[0.0])
    ]
    set_stamp(reference.header.stamp, now_ns)
    state = JointState(name=["m1"], position=[0.0], velocity=[0.0])
    set_stamp(state.header.stamp, now_ns)
    node.shaped.publish(reference)
    node.measured.publish(state)


class Driver(Node):
    """Feeds a constant error of 1 m, fresh every 5 ms; stalls the executor now and then."""

    def __init__(self, context: Context) -> None:
        super().__init__("driver", context=context)
        self.shaped = self.create_publisher(JointTrajectory, "/reference/shaped", CHAIN_QOS)
        self.measured = self.create_publisher(JointState, "/plant/measured", CHAIN_QOS)
        self.efforts: list[tuple[float, float]] = []  # (wall time received, effort)
        self.create_subscription(JointState, "/plant/effort", self._on_effort, CHAIN_QOS)
        self.create_timer(0.005, self._publish)
        self.create_timer(0.25, self._stall)

    def _publish(self) -> None:
        publish_inputs(self, self.get_clock().now().nanoseconds)

    def _stall(self) -> None:
        time.sleep(5 * PERIOD_S)  # a busy executor: the control timer comes late

    def _on_effort(self, msg: JointState) -> None:
        self.efforts.append((time.monotonic(), msg.effort[0]))


def test_realtime_pid_integrates_the_time_that_really_passed(capfd):
    """The integral is the sum of the dt the node measured on its clock, not steps * period.

    Asserted on what the node measured (each step's clock reading and dt), not on a wall
    clock seen from outside: a loaded machine makes the steps later, never the sum wrong.
    """
    node, context = controller_node(**INTEGRATOR, trigger="timer")
    #: (the step before, this step: the node's clock, ns; the dt it used); -1: none before
    measured: list[tuple[int, int, float]] = []
    step_dt_s = node._step_dt_s

    def recorded_dt_s(now_ns: int) -> float:
        before_ns = node._stepped_ns
        dt_s = step_dt_s(now_ns)
        measured.append((before_ns, now_ns, dt_s))
        return dt_s

    node._step_dt_s = recorded_dt_s
    driver = Driver(context)
    executor = make_executor(context)
    try:
        executor.add_node(node)
        executor.add_node(driver)
        spin_until(executor, lambda: len(measured) >= 60, "60 control steps")
        integral = node._effort_n
        received = [u for _, u in driver.efforts if u != 0.0]  # zero: inputs not in yet
    finally:
        executor.shutdown()
        node.destroy_node()
        driver.destroy_node()
        rclpy.try_shutdown(context=context)
    capfd.readouterr()

    assert len(measured) >= 60
    dts = [dt for _, _, dt in measured]
    assert measured[0][0] < 0 and dts[0] == PERIOD_S  # the first step: the nominal dt
    for (_, previous_ns, _), (before_ns, now_ns, dt) in itertools.pairwise(measured):
        if before_ns < 0:  # inputs timed out in between (a very loaded machine): a first step
            assert dt == PERIOD_S
            continue
        # else the time since the step before on the node's clock (at most timeout_s): the
        # time that passed, however late the timer came
        assert before_ns == previous_ns
        assert dt == min((now_ns - before_ns) / 1e9, 1.0)
    # the effort is e * the sum of those dt (an integrator, e = 1 m): the time that passed
    assert integral == pytest.approx(sum(dts), rel=1e-12)
    # the stalls made some steps late: those integrate the whole time since the last step
    assert max(dts) >= 3 * PERIOD_S, dts
    assert integral > 1.3 * len(dts) * PERIOD_S  # not steps * nominal period
    # what the driver received rises step by step and never passes the node's integral
    assert received and min(b - a for a, b in itertools.pairwise(received)) > 0.0
    assert received[0] == pytest.approx(PERIOD_S, rel=1e-9) and received[-1] <= integral


class StatePublisher(Node):
    """Publishes a reference and a state every 5 ms while ``on``; records each effort's stamp."""

    def __init__(self, context: Context) -> None:
        super().__init__("states", context=context)
        self.shaped = self.create_publisher(JointTrajectory, "/reference/shaped", CHAIN_QOS)
        self.measured = self.create_publisher(JointState, "/plant/measured", CHAIN_QOS)
        self.sent: list[int] = []
        self.efforts: list[tuple[int, float]] = []  # (stamp ns, effort)
        self.on = True
        self.create_subscription(JointState, "/plant/effort", self._on_effort, CHAIN_QOS)
        self.create_timer(0.005, self._publish)

    def _publish(self) -> None:
        if not self.on:
            return
        now_ns = self.get_clock().now().nanoseconds
        publish_inputs(self, now_ns)
        self.sent.append(now_ns)

    def _on_effort(self, msg: JointState) -> None:
        self.efforts.append((stamp_ns(msg.header.stamp), msg.effort[0]))


def test_realtime_controller_answers_each_fresh_state_and_zero_once_they_stop(capfd):
    # trigger: measured (the default): one effort per state, whatever the timer's phase; the
    # timer (every 20 ms here, four states) only commands zero once the inputs are stale
    node, context = controller_node(**{**INTEGRATOR, "timeout_s": 0.1})
    states = StatePublisher(context)
    executor = make_executor(context)
    try:
        executor.add_node(node)
        executor.add_node(states)
        spin_until(executor, lambda: len(states.sent) >= 100, "100 states sent")
        states.on = False
        answered = len(states.efforts)
        # no state comes any more: the timer commands zero
        spin_until(
            executor,
            lambda: bool(states.efforts[answered:]) and states.efforts[-1][1] == 0.0,
            "a zero effort after the states stopped",
        )
        dropped = sum(node.drops.by_reason().values())
    finally:
        executor.shutdown()
        node.destroy_node()
        states.destroy_node()
        rclpy.try_shutdown(context=context)
    capfd.readouterr()

    stepped = [stamp for stamp, effort in states.efforts[:answered] if effort != 0.0]
    # about every one of the 100 states is answered, not one in four (a tick with no state
    # since the last one steps on the state kept: a repeated stamp)
    # (a state that came older than timeout_s, on a loaded machine, is dropped, not answered)
    assert len(set(stepped)) >= 90 - dropped
    assert set(stepped) <= set(states.sent)  # each answers a state, stamped with it
    late = [effort for _, effort in states.efforts[answered:]]
    assert late and late[-1] == 0.0  # stale inputs: the timer commands zero
    assert node.zero_effort_steps >= 1


def test_realtime_dt_is_bounded(capfd):
    node, context = controller_node(**{**INTEGRATOR, "timeout_s": 0.1})
    try:
        t0 = 5_000_000_000
        assert node._step_dt_s(t0) == PERIOD_S  # first step: nominal
        assert node._step_dt_s(t0 + 3_000_000) == pytest.approx(0.003)  # as it passed
        assert node._step_dt_s(t0 + 3_000_000) == PERIOD_S  # no time passed: nominal
        assert node._step_dt_s(t0 - 1_000_000) == PERIOD_S  # the clock went back: nominal
        assert node._step_dt_s(t0 + 9_000_000_000) == 0.1  # a long stall: timeout_s at most
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    capfd.readouterr()


class Logger:
    """Records what a node's logger was asked to warn."""

    def __init__(self) -> None:
        self.warnings: list[tuple[str, dict[str, object]]] = []

    def warn(self, message: str, **kwargs: object) -> None:
        self.warnings.append((message, kwargs))


def test_drop_counter_counts_every_drop_and_warns_at_most_once_a_second():
    logger = Logger()
    drops = DropCounter(logger)
    assert drops.drop("/plant/effort", MessageFault.NON_FINITE) == 1
    assert drops.drop("/plant/effort", MessageFault.NON_FINITE) == 2
    assert drops.drop("/plant/measured", StampVerdict.STALE) == 1
    assert drops.by_reason()["dropped_non_finite"] == 2
    assert drops.by_topic() == {
        "dropped_non_finite /plant/effort": 2,
        "dropped_stale /plant/measured": 1,
    }
    assert logger.warnings == [("dropped a non_finite message on /plant/effort (1 so far)", {})]
    drops._warned -= DROP_LOG_PERIOD_S  # a second later
    drops.drop("/plant/measured", StampVerdict.STALE)
    assert logger.warnings[-1][0] == "dropped a stale message on /plant/measured (2 so far)"


def test_a_status_warns_of_the_drops_of_its_own_window_only():
    """One stale message long ago must not keep every later status at WARN; totals stay."""
    drops = DropCounter(Logger())
    assert drops.new_since_status() == 0
    drops.drop("/plant/measured", StampVerdict.STALE)
    drops.drop("/plant/measured", StampVerdict.STALE)
    assert drops.new_since_status() == 2
    assert drops.new_since_status() == 0
    assert drops.by_reason()["dropped_stale"] == 2


def test_a_dropped_message_is_cheap(monkeypatch):
    """A flood of bad messages must not starve the loop: rclpy's throttle cost 0.4 ms each.

    Counted, not timed: a burst of 10,000 drops (within one second of the node's clock)
    calls the logger once and never asks it to throttle, so no drop pays the logger's cost.
    """
    monkeypatch.setattr(diagnostics.time, "monotonic", lambda: 1000.0)  # one instant
    logger = Logger()
    drops = DropCounter(logger)
    for _ in range(10_000):
        drops.drop("/plant/measured", MessageFault.NON_FINITE)
    assert drops.by_reason()["dropped_non_finite"] == 10_000
    assert logger.warnings == [("dropped a non_finite message on /plant/measured (1 so far)", {})]
