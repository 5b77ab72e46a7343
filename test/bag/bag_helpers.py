"""Helpers of the bag tests: an isolated rclpy context and the project's messages."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

#: The project's topics (sc_spec table) and their message classes.
TOPICS = {
    "/clock": Clock,
    "/reference/raw": JointTrajectory,
    "/reference/shaped": JointTrajectory,
    "/plant/measured": JointState,
    "/plant/truth": JointState,
    "/plant/effort": JointState,
    "/diagnostics": DiagnosticArray,
}


def stamp(step: int, dt_ns: int = 1_000_000) -> Time:
    """Sim time of lockstep step ``step``."""
    sec, nanosec = divmod(step * dt_ns, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def make_message(topic: str, step: int) -> object:
    """The message the graph would publish on ``topic`` at ``step``, with distinct values."""
    t = stamp(step)
    x = 0.001 * step
    if topic == "/clock":
        return Clock(clock=t)
    if topic.startswith("/reference/"):
        message = JointTrajectory(joint_names=["m1"])
        message.header.stamp = t
        scale = 1.0 if topic.endswith("raw") else 0.5
        message.points = [
            JointTrajectoryPoint(
                positions=[scale * x], velocities=[scale * 2 * x], accelerations=[-x]
            )
        ]
        return message
    if topic == "/diagnostics":
        message = DiagnosticArray()
        message.header.stamp = t
        message.status = [
            DiagnosticStatus(
                level=DiagnosticStatus.OK,
                name="controller",
                message="ok",
                hardware_id="sim",
                values=[KeyValue(key="saturated", value=str(step % 2 == 0))],
            )
        ]
        return message
    message = JointState()
    message.header.stamp = t
    if topic == "/plant/measured":
        message.name, message.position, message.velocity = ["m1"], [x], [-x]
    elif topic == "/plant/truth":
        message.name = ["m1", "m2"]
        message.position, message.velocity, message.effort = [x, 2 * x], [-x, 3 * x], [x, 0.0]
    else:
        message.name, message.effort = ["m1"], [10 * x]
    return message


@contextmanager
def ros_context() -> Iterator[Context]:
    """An rclpy context of its own (the domain comes from ROS_DOMAIN_ID)."""
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


#: How long a test waits for an event (discovery, messages, a process) before it fails. It
#: bounds a hang, not a speed: a loaded machine is only slower, so it is generous.
WAIT_S = 300.0


def spin_until(
    executor: EventsExecutor, done: Callable[[], bool], timeout_s: float, step_s: float = 0.01
) -> bool:
    """Spin ``executor`` until ``done()`` or the timeout; return ``done()``."""
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=step_s)
    return done()
