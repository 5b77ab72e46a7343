"""The commissioning client: sends a planned joint motion to a robot and records what it did.

A thin adapter over core/excitation (the plans) for ``shaped-control commission --robot``.
The client commands one joint through the robot's own interface: ``commands``
(``std_msgs/Float64MultiArray`` on ``/<controller>/commands``, one value per joint of
``joints``, the other joints held where the first joint state found them) or
``joint_trajectory`` (one ``trajectory_msgs/JointTrajectory`` on
``/<controller>/joint_trajectory`` per plan, its points the plan's samples, stamped
``TRAJECTORY_LEAD_S`` past the latest joint state: a JointTrajectoryController starts it
exactly at its stamp, so the plan's first sample is at a time of the robot's clock that the
client knows, however long the message took). Time is the robot's: the stamps of its
``sensor_msgs/JointState`` messages. Each joint state message is answered with the plan
at its stamp (linear between samples; a lockstep plant such as ``mujoco_plant`` then steps
once per answer, so a run is deterministic), and the plan ends at the first state one
period past its last sample. A plant behind a trajectory interface steps on without
waiting for answers, so each of its plans starts from a live state: the states queued
while the client did not spin (during an identification) are dropped with the
subscription that queued them, and the plan waits for two states of a fresh subscription
with rising stamps (the robot is stepping).
Each plan is recorded by the package's recorder (the joint states, ``/payload/truth`` if
something publishes it, and the command topic) into a bag of its own.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from shaped_control.bag.cdr import decode_joint_state
from shaped_control.bag.joint_states import PAYLOAD_TRUTH
from shaped_control.core.errors import BagError, ConfigError
from shaped_control.core.excitation import JointCommand
from shaped_control.nodes.mujoco_messages import pack_commands
from shaped_control.nodes.params import values_as_overrides
from shaped_control.nodes.qos import CHAIN_QOS
from shaped_control.nodes.recorder import Recorder
from shaped_control.nodes.spin import RosProcess, stop_on_signals
from shaped_control.nodes.trajectory_cdr import encode_trajectory
from shaped_control.wire import NS_PER_S

#: Wall time (s) to keep spinning after a plan, so the last messages reach the recorder.
DRAIN_S = 0.3
#: A trajectory's stamp past the latest joint state (robot time, s): the message must reach
#: the controller before it, even from a simulator stepping faster than real time.
TRAJECTORY_LEAD_S = 2.0


class ExcitationClient(Node):
    """Answers every joint state with the running plan's position (see the module docstring)."""

    def __init__(self, spec: JointCommand, **kwargs: Any) -> None:
        super().__init__("commission_client", **kwargs)
        self.spec = spec
        kind = Float64MultiArray if spec.interface == "commands" else JointTrajectory
        self._publisher = self.create_publisher(kind, spec.command_topic, CHAIN_QOS)
        self._subscription = self._subscribe()
        self.held: dict[str, float] | None = None  # every joint where the first state had it
        self.fault: str | None = None
        self.sent = 0
        self._plan: np.ndarray | None = None
        self.start_ns: int | None = None  # the stamp of the running plan's first sample
        self._pending: int | None = None  # the stamp of a state no plan has answered
        self._rising = 0  # states with a stamp above the one before, since subscribing

    def _subscribe(self) -> Any:
        return self.create_subscription(
            JointState, self.spec.state_topic, self._on_state, CHAIN_QOS, raw=True
        )

    def fresh_states(self) -> None:
        """Drop the states queued so far: the next plan answers a state published from now on."""
        self.destroy_subscription(self._subscription)
        self._pending, self._rising = None, 0
        self._subscription = self._subscribe()

    @property
    def live(self) -> bool:
        """Whether a plan can start: an unanswered state (a trajectory: the robot stepping)."""
        if self.spec.interface == "joint_trajectory":
            return self._pending is not None and self._rising >= 2
        return self._pending is not None

    @property
    def running(self) -> bool:
        """Whether a plan is being sent."""
        return self._plan is not None

    def begin(self, samples: np.ndarray) -> None:
        """Send ``samples`` (every ``dt_s``) from the next joint state (or the pending one)."""
        self._plan, self.start_ns = np.asarray(samples, dtype=float), None
        if self.spec.interface == "joint_trajectory":
            assert self._pending is not None
            self.start_ns = self._pending + round(TRAJECTORY_LEAD_S * NS_PER_S)
            self._send_trajectory(self._plan, self.start_ns)
        if self._pending is not None:
            self._answer(self._pending)

    def _on_state(self, data: bytes) -> None:
        sample = decode_joint_state(data)
        if self.held is None:
            missing = [name for name in self.spec.joints if name not in sample.names]
            if missing:
                self.fault = (
                    f"joint {missing[0]!r} is not in {self.spec.state_topic} (it carries "
                    f"{', '.join(sample.names) or 'no joint'}): nothing was sent"
                )
                return
            self.held = {
                name: float(sample.position[sample.names.index(name)]) for name in sample.names
            }
        if self._pending is not None and sample.stamp_ns > self._pending:
            self._rising += 1
        self._pending = sample.stamp_ns
        if self._plan is not None:
            self._answer(sample.stamp_ns)

    def _answer(self, stamp_ns: int) -> None:
        """Command the plan at ``stamp_ns``, or end it one period past its last sample."""
        assert self._plan is not None
        if self.start_ns is None:
            self.start_ns = stamp_ns
        at = (stamp_ns - self.start_ns) / (self.spec.dt_s * NS_PER_S)
        if at < 0.0:  # a trajectory stamped ahead: not started yet
            return
        if at >= len(self._plan):
            self._plan = None
            return
        self._pending = None
        if self.spec.interface == "commands":
            value = float(np.interp(at, np.arange(len(self._plan)), self._plan))
            self._publisher.publish(pack_commands(self._row(value)))
            self.sent += 1

    def _row(self, value: float) -> list[float]:
        """One value per joint of ``joints``: ``value`` for the joint, the others held."""
        assert self.held is not None
        return [value if name == self.spec.joint else self.held[name] for name in self.spec.joints]

    def _send_trajectory(self, samples: np.ndarray, stamp_ns: int) -> None:
        """The plan as one trajectory from ``stamp_ns``: every sample where the motion changes."""
        change = np.flatnonzero(np.diff(samples) != 0.0)  # samples[k + 1] != samples[k]
        keep = np.union1d(np.union1d(change, change + 1), [len(samples) - 1])
        keep = keep[keep >= 1] if len(samples) > 1 else keep
        positions = np.array([self._row(float(samples[k])) for k in keep])
        velocity = np.gradient(samples, self.spec.dt_s)[keep]
        velocities = np.zeros_like(positions)
        velocities[:, self.spec.joints.index(self.spec.joint)] = velocity
        times_ns = np.rint(keep * self.spec.dt_s * NS_PER_S).astype(np.int64)
        values = (positions, velocities, np.zeros_like(positions))
        self._publisher.publish(encode_trajectory(stamp_ns, "", self.spec.joints, times_ns, values))
        self.sent += 1


@dataclass(frozen=True)
class PlanRun:
    """A plan sent and recorded: the stamp (s) of its first sample and its bag."""

    start_s: float
    bag: Path


class RobotSession:
    """One ROS process with the client; ``run`` sends and records one plan at a time."""

    def __init__(self, spec: JointCommand, timeout_s: float) -> None:
        self.spec, self.timeout_s = spec, timeout_s
        self.process = RosProcess(["commission"], stop_on_signals())
        self.client = self.process.add(ExcitationClient(spec, context=self.process.context))

    def start_positions(self) -> dict[str, float]:
        """Every joint's position in the first joint state; ConfigError if none comes."""
        self._spin_until(
            lambda: self.client.held is not None or self.client.fault is not None,
            f"no message on {self.spec.state_topic}",
        )
        if self.client.fault is not None:
            raise ConfigError(self.client.fault)
        assert self.client.held is not None
        return dict(self.client.held)

    def run(self, samples: np.ndarray, bag: Path) -> PlanRun:
        """Send ``samples`` and record them into ``bag``; the stamp of the first sample."""
        recorder = self.process.add(self._recorder(bag))
        if self.spec.interface == "joint_trajectory":
            self.client.fresh_states()
        try:
            self._spin_until(
                lambda: self._recording(recorder) and self.client.live,
                f"the recorder did not subscribe to {self.spec.state_topic}",
            )
            self.client.begin(samples)
            seconds = len(samples) * self.spec.dt_s
            self._spin_until(
                lambda: not self.client.running, f"the plan of {seconds:.1f} s did not end", seconds
            )
            drain = time.monotonic() + DRAIN_S
            self.process.spin(lambda: time.monotonic() > drain)
        finally:
            recorder.close()
            self.process.executor.remove_node(recorder)
            self.process.nodes.remove(recorder)
            recorder.destroy_node()
        if recorder.failure:
            raise BagError(f"the recording of {bag} failed: {recorder.failure}")
        assert self.client.start_ns is not None
        return PlanRun(self.client.start_ns / NS_PER_S, bag)

    def close(self) -> None:
        """End the process (the client's last command stays with the robot)."""
        self.process.close()

    def _recorder(self, bag: Path) -> Recorder:
        topics = [self.spec.state_topic, PAYLOAD_TRUTH, self.spec.command_topic]
        given = {
            "output_dir": str(bag.parent),
            "run_name": bag.name,
            "topics": topics,
            "discovery_period_s": 0.05,
        }
        return Recorder(
            f"recorder_{bag.name}",
            context=self.process.context,
            parameter_overrides=values_as_overrides(given),
        )

    def _recording(self, recorder: Recorder) -> bool:
        """Whether the recorder records every wanted topic that has a publisher."""
        wanted = {self.spec.state_topic, self.spec.command_topic}
        if self.client.count_publishers(PAYLOAD_TRUTH) > 0:
            wanted.add(PAYLOAD_TRUTH)
        return wanted <= set(recorder.recorded_topics)

    def _spin_until(self, done: Any, why: str, extra_s: float = 0.0) -> None:
        """Spin until ``done()``; ConfigError ``why`` after the timeout (plus ``extra_s``).

        A signal ends the wait as KeyboardInterrupt (the command says ``interrupted``).
        """
        deadline = time.monotonic() + self.timeout_s + extra_s
        self.process.spin(lambda: done() or time.monotonic() > deadline)
        if self.process.stop.is_set():
            raise KeyboardInterrupt  # SIGINT or SIGTERM: the robot keeps its last command
        if not done():
            raise ConfigError(f"{why} within {self.timeout_s + extra_s:g} s (wall time)")
