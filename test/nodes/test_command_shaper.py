"""The command shaper over real DDS: each input type shaped and published, bad input refused."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from node_helpers import WAIT_S
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_control.core.discrete import shape_signal
from shaped_control.core.errors import ConfigError
from shaped_control.core.joint_shapers import design_joint_shapers
from shaped_control.core.jtc_interpolation import Knots, sample
from shaped_control.core.plant import TwoMassParams, TwoMassPlant
from shaped_control.nodes.command_shaper import CommandShaperNode
from shaped_control.nodes.params import values_as_overrides
from shaped_control.nodes.spin import RosProcess

pytestmark = pytest.mark.ros

NS = 1_000_000_000
ARM = ("shoulder", "elbow")
DESIGN = {
    "shoulder.type": "zvd",
    "shoulder.wn_rad_s": 6.0,
    "elbow.type": "zv",
    "elbow.wn_rad_s": 12.0,
}
#: How long a test waits for DDS before it fails (a bound, never a measurement).
PATIENCE_S = WAIT_S  # event waits: generous, a loaded machine is only slower


class Bench:
    """A command shaper and a client node in one process, spun by hand."""

    def __init__(self, **values: Any) -> None:
        self.process = RosProcess(["test"])
        overrides = values_as_overrides(values)
        try:
            node = CommandShaperNode(context=self.process.context, parameter_overrides=overrides)
        except ConfigError:
            self.process.close()
            raise
        self.shaper = self.process.add(node)
        self.client = self.process.add(Node("client", context=self.process.context))
        self.received: list[Any] = []
        self.diagnostics: list[DiagnosticArray] = []

    def listen(self, kind: type, topic: str) -> None:
        self.client.create_subscription(kind, topic, self.received.append, 100)
        self.client.create_subscription(
            DiagnosticArray, "/diagnostics", self.diagnostics.append, 10
        )

    def publisher(self, kind: type, topic: str):
        publisher = self.client.create_publisher(kind, topic, 100)
        self.until(lambda: publisher.get_subscription_count() > 0)
        return publisher

    def until(self, done: Callable[[], bool]) -> None:
        deadline = time.monotonic() + PATIENCE_S
        while not done():
            assert time.monotonic() < deadline, "timed out waiting on DDS"
            self.process.executor.spin_once(timeout_sec=0.01)

    def status(self) -> dict[str, str]:
        """The key-values of the shaper's latest diagnostics (after a fresh one)."""
        self.diagnostics.clear()
        self.shaper.publish_diagnostics()
        self.until(lambda: bool(self.diagnostics))
        return {kv.key: kv.value for kv in self.diagnostics[-1].status[0].values}

    def close(self) -> None:
        self.process.close()


@contextmanager
def bench(**values: Any) -> Iterator[Bench]:
    running = Bench(**values)
    try:
        yield running
    finally:
        running.close()


def trajectory(
    positions: list[list[float]], step_s: float = 0.5, names=ARM, stamp_ns: int = 0
) -> JointTrajectory:
    message = JointTrajectory(joint_names=list(names))
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, NS)
    message.header.frame_id = "base_link"
    for index, row in enumerate(positions):
        sec, nanosec = divmod(round((index + 1) * step_s * NS), NS)
        message.points.append(
            JointTrajectoryPoint(positions=row, time_from_start=Duration(sec=sec, nanosec=nanosec))
        )
    return message


def test_a_joint_trajectory_is_shaped_and_equals_the_offline_convolution():
    values = {"joints": list(ARM), "input": "joint_trajectory", "sample_period_s": 0.01, **DESIGN}
    with bench(**values) as b:
        b.listen(JointTrajectory, "/joint_trajectory_controller/joint_trajectory")
        publisher = b.publisher(JointTrajectory, "/command_shaper/joint_trajectory")
        sent = trajectory([[0.0, 0.0], [0.4, -0.2], [1.0, 0.5]])
        publisher.publish(sent)
        b.until(lambda: b.received)
        out = b.received[0]
        assert out.joint_names == list(ARM) and out.header.frame_id == "base_link"
        assert (out.header.stamp.sec, out.header.stamp.nanosec) == (0, 0)
        assert list(out.points[-1].positions) == [1.0, 0.5]  # exactly the input's end
        times = np.array(
            [p.time_from_start.sec + p.time_from_start.nanosec / NS for p in out.points]
        )
        p, v, a = (
            np.array([getattr(point, f) for point in out.points])
            for f in ("positions", "velocities", "accelerations")
        )
        executed = sample(Knots(times, p, v, a), times)  # as the controller interpolates it
        raw_knots = Knots(
            np.array([0.0, 0.5, 1.0, 1.5]),
            np.array([[0.0, 0.0], [0.0, 0.0], [0.4, -0.2], [1.0, 0.5]]),
        )
        raw = sample(raw_knots, times)
        for column, shaper in enumerate(b.shaper.trajectory.shapers):
            kernel = np.zeros(shaper.length)
            kernel[shaper.delays] = shaper.amplitudes
            offline = np.convolve(raw.positions[:, column], kernel)[: len(times)]
            np.testing.assert_allclose(executed.positions[:, column], offline, rtol=0, atol=1e-9)
        assert b.status()["shaped"] == "1"


def test_a_second_trajectory_replaces_the_first_without_a_jump():
    values = {"joints": list(ARM), "input": "joint_trajectory", "sample_period_s": 0.01, **DESIGN}
    with bench(**values) as b:
        b.listen(JointTrajectory, "/joint_trajectory_controller/joint_trajectory")
        publisher = b.publisher(JointTrajectory, "/command_shaper/joint_trajectory")
        publisher.publish(trajectory([[1.0, 1.0], [2.0, 2.0]], step_s=1.0))
        b.until(lambda: len(b.received) == 1)
        publisher.publish(trajectory([[0.0, 0.0]], step_s=1.0))
        b.until(lambda: len(b.received) == 2)
        first, second = b.received
        # the second starts where the first's shaped output is at the time it arrived
        positions = np.array([p.positions for p in first.points])
        start = np.array(second.points[0].positions)
        assert np.min(np.abs(positions - start).sum(axis=1)) < 1e-12
        assert list(second.points[-1].positions) == [0.0, 0.0]


def test_bad_trajectories_are_refused_counted_and_never_reach_the_controller():
    values = {"joints": list(ARM), "input": "joint_trajectory", "max_samples": 500, **DESIGN}
    bad = [
        trajectory([[0.0, 0.0]], names=("shoulder", "shoulder")),
        trajectory([[0.0, 0.0]], names=("shoulder", "knee")),
        trajectory([[0.0, float("nan")]]),
        trajectory([]),
        trajectory([[0.0, 0.0, 1.0]]),
        trajectory([[0.0, 0.0]] * 501),
        trajectory([[0.0, 0.0], [1.0, 1.0]], step_s=10.0),  # 20 s: 4,000 samples > 500
    ]
    bad[4].joint_names = list(ARM)
    times = trajectory([[0.0, 0.0], [1.0, 1.0]])
    times.points[1].time_from_start = times.points[0].time_from_start
    bad.append(times)
    with bench(**values) as b:
        b.listen(JointTrajectory, "/joint_trajectory_controller/joint_trajectory")
        publisher = b.publisher(JointTrajectory, "/command_shaper/joint_trajectory")
        for message in bad:
            publisher.publish(message)
        b.until(lambda: sum(b.shaper.drops.counts.values()) == len(bad))
        status = b.status()
        assert status["dropped_misnamed"] == "2" and status["dropped_non_finite"] == "1"
        assert status["dropped_malformed"] == str(len(bad) - 3)
        assert "points[1].time_from_start=0.5 s is not after points[0]" in status["last_refusal"]
        publisher.publish(trajectory([[0.1, 0.1]]))  # a good one still passes, and only it
        b.until(lambda: b.received)
        assert len(b.received) == 1 and list(b.received[0].points[-1].positions) == [0.1, 0.1]


def _time(ns: int) -> Time:
    sec, nanosec = divmod(ns, NS)
    return Time(sec=sec, nanosec=nanosec)


class Lockstep:
    """Drives a lockstep command shaper: a setpoint when asked, then one /clock tick per period."""

    def __init__(self, b: Bench, kind: type, topic: str) -> None:
        self.b = b
        self.clock = b.client.create_publisher(Clock, "/clock", 100)
        self.publisher = b.publisher(kind, topic)
        b.until(lambda: self.clock.get_subscription_count() > 0)

    def send(self, message: Any, values: list[float]) -> None:
        self.publisher.publish(message)
        self.b.until(lambda: self.b.shaper.stream._latest == values)

    def tick(self, time_ns: int) -> Any:
        count = len(self.b.received)
        self.clock.publish(Clock(clock=_time(time_ns)))
        self.b.until(lambda: len(self.b.received) == count + 1)
        return self.b.received[-1]


@pytest.mark.parametrize("interface", ["position", "velocity"])
def test_forward_commands_are_shaped_sample_by_sample_in_lockstep(interface):
    values = {
        "joints": list(ARM),
        "input": "commands",
        "interface": interface,
        "mode": "lockstep",
        "sample_period_s": 0.01,
        "timeout_s": 100.0,
        **DESIGN,
    }
    with bench(**values) as b:
        b.listen(Float64MultiArray, "/forward_position_controller/commands")
        drive = Lockstep(b, Float64MultiArray, "/command_shaper/commands")
        ramp = np.minimum(np.arange(60) * 0.05, 1.0)
        held = []
        for k in range(60):
            if k % 3 == 0:  # setpoints at a third of the rate: each is held for three periods
                drive.send(Float64MultiArray(data=[ramp[k], -ramp[k]]), [ramp[k], -ramp[k]])
            held.append(ramp[k - k % 3])
            drive.tick(k * 10_000_000)
        out = np.array([m.data for m in b.received])
        for column, sign in enumerate((1.0, -1.0)):
            expected = shape_signal(
                b.shaper.stream.bank._streams[column].shaper, sign * np.array(held)
            )
            np.testing.assert_allclose(out[:, column], expected, rtol=0, atol=1e-12)


def test_a_command_of_the_wrong_length_or_not_finite_is_refused():
    values = {"joints": list(ARM), "input": "commands", "mode": "realtime", **DESIGN}
    with bench(**values) as b:
        b.listen(Float64MultiArray, "/forward_position_controller/commands")
        publisher = b.publisher(Float64MultiArray, "/command_shaper/commands")
        publisher.publish(Float64MultiArray(data=[1.0, 2.0, 3.0]))
        publisher.publish(Float64MultiArray(data=[1.0, float("inf")]))
        b.until(lambda: sum(b.shaper.drops.counts.values()) == 2)
        status = b.status()
        assert status["dropped_malformed"] == "1" and status["dropped_non_finite"] == "1"
        assert "data[1]=inf is not finite" in status["last_refusal"]
        for _ in range(20):
            b.process.executor.spin_once(timeout_sec=0.01)
        assert not b.received  # nothing reached the controller


def test_joint_state_setpoints_are_shaped_in_realtime_and_a_missing_joint_is_refused():
    values = {
        "joints": list(ARM),
        "input": "joint_states",
        "mode": "realtime",
        "sample_period_s": 0.005,
        **DESIGN,
    }
    with bench(**values) as b:
        b.listen(JointState, "/joint_command_controller/joint_commands")
        publisher = b.publisher(JointState, "/command_shaper/joint_commands")
        publisher.publish(JointState(name=["elbow"], position=[1.0]))
        b.until(lambda: sum(b.shaper.drops.counts.values()) == 1)
        assert "joint 'shoulder' of the params is not in name=['elbow']" in b.shaper.last_refusal
        assert not b.received
        for setpoint in ([0.0, 0.0], [0.25, 0.5]):
            message = JointState(
                name=["elbow", "wrist", "shoulder"], position=[setpoint[1], 9.0, setpoint[0]]
            )
            message.header.stamp = b.client.get_clock().now().to_msg()
            publisher.publish(message)
            b.until(
                lambda setpoint=setpoint: (
                    len(b.received) > 2
                    and np.allclose(b.received[-1].position, setpoint, atol=1e-12)
                )
            )
        assert b.received[-1].name == list(ARM)
        shoulder = np.array([m.position[0] for m in b.received])
        assert (
            np.all(np.diff(shoulder) >= -1e-15) and shoulder.max() <= 0.25 + 1e-12
        )  # shaped, no overshoot
        assert len(set(np.round(shoulder, 9))) > 3  # it went there in steps, not at once


@pytest.mark.parametrize("stamped", [False, True])
def test_a_twist_is_shaped_per_axis_and_stops_when_stale(stamped):
    values = {
        "joints": ["linear.x"],
        "input": "twist_stamped" if stamped else "twist",
        "mode": "lockstep",
        "sample_period_s": 0.01,
        "timeout_s": 0.05,
        "linear.x.type": "zv",
        "linear.x.wn_rad_s": 10.0,
    }
    kind = TwistStamped if stamped else Twist
    with bench(**values) as b:
        b.listen(kind, "/diff_drive_controller/cmd_vel")
        drive = Lockstep(b, kind, "/command_shaper/cmd_vel")
        drive.clock.publish(Clock(clock=_time(NS)))
        b.until(lambda: b.shaper.now_ns() == NS)
        command = kind()
        twist = command.twist if stamped else command
        twist.angular.z = 0.3  # not shaped: it passes while fresh
        if stamped:
            command.header.stamp, command.header.frame_id = _time(NS), "base_link"
        drive.send(command, [0.0])
        drive.tick(NS)
        twist.linear.x = 1.0
        if stamped:
            command.header.stamp = _time(NS + 10_000_000)
        drive.send(command, [1.0])
        out = [drive.tick(NS + k * 10_000_000) for k in range(1, 60)]
        speeds = [(m.twist if stamped else m).linear.x for m in out]
        turns = [(m.twist if stamped else m).angular.z for m in out]
        assert 0.0 < speeds[0] < 1.0 and turns[0] == 0.3  # shaped: the first impulse's share
        assert max(speeds) <= 1.0 + 1e-12
        assert speeds[-1] == 0.0 and turns[-1] == 0.0  # stale after 0.05 s: stopped, shaped
        if stamped:
            assert out[-1].header.frame_id == "base_link"
            assert (out[-1].header.stamp.sec, out[-1].header.stamp.nanosec) == (1, 590_000_000)
        assert b.status()["stale_events"] == "1"


def test_a_shaper_change_at_runtime_is_refused_when_bad_and_applied_without_a_jump():
    values = {
        "joints": list(ARM),
        "input": "commands",
        "mode": "lockstep",
        "sample_period_s": 0.01,
        "timeout_s": 100.0,
        **DESIGN,
    }
    with bench(**values) as b:
        result = b.shaper.set_parameters([Parameter("elbow.zeta", value=1.5)])[0]
        assert (
            not result.successful
            and "command_shaper.elbow.zeta=1.5 is out of range" in result.reason
        )
        result = b.shaper.set_parameters([Parameter("elbow.wn_rad_s", value=400.0)])[0]
        assert (
            not result.successful
            and "joint elbow" in result.reason
            and "too coarse" in result.reason
        )
        b.listen(Float64MultiArray, "/forward_position_controller/commands")
        drive = Lockstep(b, Float64MultiArray, "/command_shaper/commands")
        for k in range(60):
            if k == 20:
                assert b.shaper.set_parameters([Parameter("elbow.type", value="zvd")])[0].successful
            drive.send(Float64MultiArray(data=[0.01 * k, 0.01 * k]), [0.01 * k, 0.01 * k])
            drive.tick(k * 10_000_000)
        elbow = np.array([m.data[1] for m in b.received])
        # a ramp of 0.01 a period, shaped: never a step larger than the input's, switch included
        assert np.all(np.abs(np.diff(elbow)) <= 0.01 + 1e-12)
        zvd = design_joint_shapers(b.shaper.parameters.values, ARM, 0.01)[1]
        assert b.shaper.parameters.values["elbow.type"] == "zvd"
        np.testing.assert_array_equal(b.shaper.stream.bank._streams[1].shaper.delays, zvd.delays)


def test_bad_start_up_values_are_one_line_errors():
    with pytest.raises(ConfigError, match=r"joints=\[\] has 0 names"):
        Bench(input="commands")
    with pytest.raises(ConfigError, match=r"joints\[0\]='wheel' is not an axis of a twist"):
        Bench(joints=["wheel"], input="twist")


def residual(params: TwoMassParams, reference: np.ndarray, dt: float, settle_s: float) -> float:
    """Peak |x2 - x1| after ``settle_s`` of a stiff PD on mass 1 tracking (position, velocity)."""
    plant = TwoMassPlant(params, dt)
    state, peak = plant.initial_state(), 0.0
    for k, (r, rv) in enumerate(reference):
        state = plant.step(state, 4000.0 * (r - state[0]) + 300.0 * (rv - state[1]))
        peak = max(peak, abs(state[2] - state[0])) if k * dt >= settle_s else peak
    return peak


def test_a_multi_joint_trajectory_through_the_node_to_a_two_mass_plant_per_joint():
    """Each joint's own mode, zvd for it: its residual vibration falls as for one joint alone."""
    plants = {joint: TwoMassParams(m2_kg=m2) for joint, m2 in zip(ARM, (0.1, 0.05), strict=True)}
    peaks = {}
    for label, shaped in (("shaped", True), ("unshaped", False)):
        design = {}
        for joint, params in plants.items():
            mode = params.second_mode
            design.update(
                {
                    f"{joint}.type": "zvd" if shaped else "none",
                    f"{joint}.wn_rad_s": mode.wn_rad_s,
                    f"{joint}.zeta": mode.zeta,
                }
            )
        values = {
            "joints": list(ARM),
            "input": "joint_trajectory",
            "sample_period_s": 0.001,
            **design,
        }
        with bench(**values) as b:
            b.listen(JointTrajectory, "/joint_trajectory_controller/joint_trajectory")
            publisher = b.publisher(JointTrajectory, "/command_shaper/joint_trajectory")
            publisher.publish(trajectory([[0.0, 0.0], [0.5, -0.8], [0.5, -0.8]], step_s=1.0))
            b.until(lambda: b.received)
            out = b.received[0]
        times = np.array(
            [p.time_from_start.sec + p.time_from_start.nanosec / NS for p in out.points]
        )
        p, v, a = (
            np.array([getattr(point, f) for point in out.points])
            for f in ("positions", "velocities", "accelerations")
        )
        executed = sample(
            Knots(times, p, v, a), np.arange(6000) * 0.001
        )  # as the controller runs it
        peaks[label] = [
            residual(
                plants[joint],
                np.stack([executed.positions[:, c], executed.velocities[:, c]], 1),
                0.001,
                4.0,
            )
            for c, joint in enumerate(ARM)
        ]
    for shaped, unshaped in zip(peaks["shaped"], peaks["unshaped"], strict=True):
        assert unshaped > 1e-3 and shaped < 0.05 * unshaped, peaks


def test_in_lockstep_a_trajectorys_now_is_the_clock_and_a_future_stamp_is_kept():
    values = {
        "joints": list(ARM),
        "input": "joint_trajectory",
        "mode": "lockstep",
        "sample_period_s": 0.01,
        **DESIGN,
    }
    with bench(**values) as b:
        b.listen(JointTrajectory, "/joint_trajectory_controller/joint_trajectory")
        clock = b.client.create_publisher(Clock, "/clock", 100)
        publisher = b.publisher(JointTrajectory, "/command_shaper/joint_trajectory")
        b.until(lambda: clock.get_subscription_count() > 0)
        clock.publish(Clock(clock=_time(5 * NS)))
        b.until(lambda: b.shaper.now_ns() == 5 * NS)
        publisher.publish(trajectory([[1.0, 1.0], [2.0, 2.0]], step_s=1.0))
        b.until(lambda: len(b.received) == 1)
        clock.publish(Clock(clock=_time(5_100_000_000)))
        b.until(lambda: b.shaper.now_ns() == 5_100_000_000)
        publisher.publish(trajectory([[0.0, 0.0]], step_s=1.0, stamp_ns=5_300_000_000))
        b.until(lambda: len(b.received) == 2)
        first, second = b.received
        assert (second.header.stamp.sec, second.header.stamp.nanosec) == (5, 300_000_000)
        assert (second.points[0].time_from_start.sec, second.points[0].time_from_start.nanosec) == (
            0,
            0,
        )
        # the first ran from t = 5 s (its "now"): its sample at 5.3 s is where the second starts
        np.testing.assert_allclose(
            second.points[0].positions, first.points[30].positions, atol=1e-12
        )
