"""A composed lockstep run of the MuJoCo plant: the plant, a commander and a recorder.

One process, one EventsExecutor (as the package's own graph): the plant publishes the
joint states at t_k, the ``Commander`` answers each with the command of a schedule (a
function of t_k and the joint states: an open-loop move, an excitation, a shaped
trajectory), and the plant steps. With a recorder, /joint_states and /payload/truth are
recorded to a bag, and the first step waits until the recorder has subscribed to both.
``run_trajectories`` runs the plant with its JointTrajectory input: a ``Sender`` publishes
a user's trajectories (to the plant, or to a command shaper in front of it), each at a
given sim time. Used by the tests and by bench/ to run real MuJoCo plants through real
topics.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_control.bag.cdr import leading_stamp_ns
from shaped_control.core.errors import ConfigError
from shaped_control.nodes.command_shaper import CommandShaperNode
from shaped_control.nodes.mujoco_messages import pack_commands
from shaped_control.nodes.mujoco_plant import JOINT_STATES, NODE, TRUTH, MujocoPlantNode
from shaped_control.nodes.params import values_as_overrides
from shaped_control.nodes.qos import CHAIN_QOS
from shaped_control.nodes.recorder import Recorder
from shaped_control.nodes.spin import SPIN_TIMEOUT_S, RosProcess
from shaped_control.wire import NS_PER_S

#: The shipped arm behind the trajectory input: its joints, its motors, the follower's PIDs.
ARM_PLANT = {
    "model": "arm", "joints": "shoulder,elbow", "actuators": "shoulder_motor,elbow_motor",
    "command_interface": "effort", "kp": "600,300", "kd": "60,30", "effort_limit": "300,200",
}  # fmt: skip
#: A schedule: the command (one value per actuator) for sim time t_k (s).
Schedule = Callable[[float], Sequence[float]]
#: Longest wall time (s) for the nodes (and the recorder) to discover each other.
DISCOVERY_TIMEOUT_S = 10.0
#: Wall time (s) to keep spinning after the end, so the last messages reach the recorder.
DRAIN_S = 0.3


class Commander(Node):
    """Answers every joint-state message at t_k with ``schedule(t_k)`` on the plant's commands."""

    def __init__(self, schedule: Schedule, **kwargs: Any) -> None:
        super().__init__("commander", **kwargs)
        self._schedule = schedule
        self._publisher = self.create_publisher(Float64MultiArray, f"/{NODE}/commands", CHAIN_QOS)
        self.create_subscription(JointState, JOINT_STATES, self._on_state, CHAIN_QOS, raw=True)

    def _on_state(self, data: bytes) -> None:
        self._publisher.publish(pack_commands(self._schedule(leading_stamp_ns(data) / NS_PER_S)))


@dataclass(frozen=True)
class MujocoRun:
    """What the plant published, one row per step: t_k (s), then positions, velocities, efforts."""

    history: np.ndarray
    joints: tuple[str, ...]
    wall_s: float  # from the first step to the end
    fault: str | None
    bag: Path | None
    status: dict[str, object] = field(default_factory=dict)  # the plant's diagnostics at the end

    @property
    def steps(self) -> int:
        """Steps run."""
        return len(self.history)

    def column(self, field: str, joint: str) -> np.ndarray:
        """``field`` (position, velocity, effort) of ``joint`` over the run."""
        offset = ("position", "velocity", "effort").index(field) * len(self.joints)
        return self.history[:, 1 + offset + self.joints.index(joint)]


def run_mujoco(
    plant: Mapping[str, Any],
    schedule: Schedule,
    *,
    record_to: Path | None = None,
    wall_timeout_s: float = 600.0,
) -> MujocoRun:
    """Run the plant (``plant``: its parameters, duration_s set) in lockstep with ``schedule``.

    ``record_to``: a bag directory to record /joint_states and /payload/truth to.
    Raises ConfigError for bad parameters or if the nodes never discover each other.
    """
    values = {"mode": "lockstep", **plant}
    if not float(values.get("duration_s", 0.0)) > 0.0:
        raise ConfigError("duration_s must be > 0 for a composed run (it ends the run)")
    process = RosProcess(["mujoco_run"])
    try:
        node = process.add(
            MujocoPlantNode(
                context=process.context,
                parameter_overrides=values_as_overrides(values),
                autostart=False,
                record_history=True,
            )
        )
        process.add(Commander(schedule, context=process.context))
        recorder = None if record_to is None else process.add(_recorder(process, record_to))
        _wait_ready(process, node, recorder)
        wall_s = _spin_run(process, node, wall_timeout_s)
        if recorder is not None:
            drain = time.monotonic() + DRAIN_S
            process.spin(lambda: time.monotonic() > drain)
        status = node.status()[2]
    finally:
        process.close()
    history = np.array(node.history, dtype=float)
    return MujocoRun(history, node.plant.joint_names, wall_s, node.fault, record_to, status)


def _spin_run(
    process: RosProcess,
    node: MujocoPlantNode,
    wall_timeout_s: float,
    each_step: Callable[[], None] | None = None,
) -> float:
    """Start the plant and spin until it is done (or the deadline); return the wall time (s).

    ``each_step`` is called after every step.
    The executor spins in C++ until the plant's step callback ends the run, as the
    package's graph does: no Python loop runs between two events.
    """
    end = Future()
    started = time.monotonic()
    deadline = started + wall_timeout_s

    def after_step() -> None:
        if each_step is not None:
            each_step()
        if (node.done or time.monotonic() > deadline) and not end.done():
            end.set_result(None)

    node.on_step = after_step
    node.start()
    while not end.done() and not node.done and process.context.ok():
        if time.monotonic() > deadline:
            break
        process.executor.spin_until_future_complete(end, SPIN_TIMEOUT_S)
    node.on_step = None
    node.stop()
    return time.monotonic() - started


def _recorder(process: RosProcess, bag: Path) -> Node:
    given = {
        "output_dir": str(bag.parent),
        "run_name": bag.name,
        "topics": [JOINT_STATES, TRUTH],
        "discovery_period_s": 0.05,
    }
    return Recorder(context=process.context, parameter_overrides=values_as_overrides(given))


def _wait_ready(process: RosProcess, node: MujocoPlantNode, recorder: Any) -> None:
    """Spin until the commander is matched and the recorder (if any) records both topics."""
    deadline = time.monotonic() + DISCOVERY_TIMEOUT_S

    def ready() -> bool:
        wanted = {JOINT_STATES, TRUTH} if node.plant.has_payload else {JOINT_STATES}
        recording = recorder is None or wanted <= set(recorder.recorded_topics)
        subscribers = 1 if recorder is None else 2
        states = node.state_subscribers() >= subscribers
        return node.ready() and recording and states

    process.spin(lambda: ready() or time.monotonic() > deadline)
    if not ready():
        raise ConfigError(f"the nodes did not discover each other in {DISCOVERY_TIMEOUT_S} s")


def joint_trajectory(
    joints: Sequence[str], stamp_s: float, points: Sequence[tuple[float, Sequence[float]]]
) -> JointTrajectory:
    """A user's JointTrajectory of (time from start (s), positions), stamped ``stamp_s``.

    A stamp of 0 means "now", as for a JointTrajectoryController.
    """
    message = JointTrajectory(joint_names=list(joints))
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(round(stamp_s * 1e9), 10**9)
    for at_s, positions in points:
        sec, nanosec = divmod(round(at_s * 1e9), 10**9)
        point = JointTrajectoryPoint(positions=[float(value) for value in positions])
        point.time_from_start = Duration(sec=sec, nanosec=nanosec)
        message.points.append(point)
    return message


def write_shaper_params(
    path: Path, joints: Sequence[str], kind: str, modes: Sequence[tuple[float, float]]
) -> Path:
    """A params file for a lockstep command shaper in front of the plant's trajectory input.

    Every joint gets a ``kind`` shaper for all ``modes`` ((wn_rad_s, zeta), convolved).
    """
    (wn, zeta), *extra = modes
    rows = [f"type: {kind}", f"wn_rad_s: {wn!r}", f"zeta: {zeta!r}"]
    if extra:
        rows += [f"extra_modes_wn_rad_s: {[m[0] for m in extra]!r}",
                 f"extra_modes_zeta: {[m[1] for m in extra]!r}"]  # fmt: skip
    own = "".join(f"    {joint}:\n" + "".join(f"      {row}\n" for row in rows) for joint in joints)
    path.write_text(
        "command_shaper:\n  ros__parameters:\n    mode: lockstep\n    input: joint_trajectory\n"
        f"    controller: {NODE}\n    joints: [{', '.join(joints)}]\n" + own,
        encoding="utf-8",
    )
    return path


class Sender(Node):
    """Publishes a user's JointTrajectory messages on ``topic``, each when sim time is due."""

    def __init__(
        self, topic: str, trajectories: Sequence[tuple[float, JointTrajectory]], **kwargs: Any
    ) -> None:
        super().__init__("trajectory_sender", **kwargs)
        self._publisher = self.create_publisher(JointTrajectory, topic, CHAIN_QOS)
        self._pending = sorted(trajectories, key=lambda item: item[0])
        self.sent = 0

    @property
    def matched(self) -> bool:
        """Whether the receiver has subscribed."""
        return self._publisher.get_subscription_count() > 0

    def send_due(self, t_s: float) -> None:
        """Publish every trajectory due at or before ``t_s``."""
        while self._pending and self._pending[0][0] <= t_s:
            self._publisher.publish(self._pending.pop(0)[1])
            self.sent += 1


@dataclass(frozen=True)
class FollowedRun:
    """A run of the plant's trajectory input: what it published, and its node's counts."""

    run: MujocoRun
    payload: np.ndarray  # (steps, 3) the payload's world position at every state

    @property
    def status(self) -> dict[str, object]:
        """The plant's diagnostics values at the end."""
        return self.run.status


def run_trajectories(
    plant: Mapping[str, Any],
    trajectories: Sequence[tuple[float, JointTrajectory]],
    *,
    shaper_params: Path | None = None,
    wall_timeout_s: float = 600.0,
) -> FollowedRun:
    """Run the plant (``plant``: parameters, duration_s set) following ``trajectories``.

    Each is (sim time to send it at, message); those due at 0 are taken before the first
    step, and the plant holds after sending one until it has taken it (equal runs).
    ``shaper_params``: a params file with a ``command_shaper`` section; the messages then
    go to the command shaper, whose shaped output feeds the plant.
    """
    values = {"mode": "lockstep", "input": "joint_trajectory", **plant}
    argv = ["mujoco_run"]
    if shaper_params is not None:
        argv += ["--ros-args", "--params-file", str(shaper_params)]
    process = RosProcess(argv)
    try:
        node = process.add(MujocoPlantNode(
            context=process.context, parameter_overrides=values_as_overrides(values),
            autostart=False, record_history=True,
        ))  # fmt: skip
        topic = f"/{NODE}/joint_trajectory"
        if shaper_params is not None:
            process.add(CommandShaperNode(context=process.context))
            topic = "/command_shaper/joint_trajectory"
        sender = process.add(Sender(topic, trajectories, context=process.context))
        _wait_followed(process, node, sender)
        node.hold = lambda: _taken(node) < sender.sent
        wall_s = _spin_run(
            process, node, wall_timeout_s, lambda: sender.send_due(node.time_ns / NS_PER_S)
        )
        status = node.status()[2]
    finally:
        process.close()
    history = np.array(node.history, dtype=float)
    run = MujocoRun(history, node.plant.joint_names, wall_s, node.fault, None, status)
    return FollowedRun(run, np.array(node.payload_history, dtype=float))


def _taken(node: MujocoPlantNode) -> int:
    """How many trajectories the plant has taken or refused."""
    assert node.trajectory is not None
    return node.trajectory.received + node.refused_trajectories


def _wait_followed(process: RosProcess, node: MujocoPlantNode, sender: Sender) -> None:
    """Spin until the chain is matched and the plant took the trajectories due at 0."""
    deadline = time.monotonic() + DISCOVERY_TIMEOUT_S
    process.spin(lambda: (node.commanded() and sender.matched) or time.monotonic() > deadline)
    if not (node.commanded() and sender.matched):
        raise ConfigError(f"the nodes did not discover each other in {DISCOVERY_TIMEOUT_S} s")
    sender.send_due(0.0)
    process.spin(lambda: _taken(node) >= sender.sent or time.monotonic() > deadline)
    if _taken(node) < sender.sent:
        raise ConfigError(
            f"the plant did not get the first trajectories in {DISCOVERY_TIMEOUT_S} s"
        )
