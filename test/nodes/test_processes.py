"""The nodes as separate processes over real DDS: realtime timeouts, lockstep waiting."""

from __future__ import annotations

import time
from collections.abc import Callable
from itertools import pairwise

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from node_helpers import WAIT_S, NodeProcess, write_params
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import JointState

from shaped_control.nodes.messages import stamp_ns
from shaped_control.nodes.qos import CHAIN_QOS, DIAGNOSTICS_QOS
from shaped_control.nodes.spin import make_executor

pytestmark = [pytest.mark.ros, pytest.mark.slow]

NODES = ("plant", "controller", "shaper", "trajectory")


class Observer:
    """A node of the test process watching the efforts, the truth and the diagnostics."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node("observer", context=self.context)
        self.efforts: list[float] = []  # as received
        self.truth_stamps: list[int] = []
        self.statuses: dict[str, tuple[int, str, dict[str, str]]] = {}
        self.reports: dict[str, int] = {}  # how many statuses came, per name
        self.node.create_subscription(JointState, "/plant/effort", self._on_effort, CHAIN_QOS)
        self.node.create_subscription(JointState, "/plant/truth", self._on_truth, CHAIN_QOS)
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics", self._on_diagnostics, DIAGNOSTICS_QOS
        )
        self.executor = make_executor(self.context)
        self.executor.add_node(self.node)

    def _on_effort(self, msg: JointState) -> None:
        self.efforts.append(msg.effort[0])

    def _on_truth(self, msg: JointState) -> None:
        self.truth_stamps.append(stamp_ns(msg.header.stamp))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.statuses[status.name] = (status.level[0], status.message, values)
            self.reports[status.name] = self.reports.get(status.name, 0) + 1

    def wait_for(self, condition: Callable[[], bool], what: str) -> None:
        """Spin until ``condition()``: an event; WAIT_S only bounds a hang."""
        deadline = time.monotonic() + WAIT_S
        while not condition():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            self.executor.spin_once(timeout_sec=0.02)

    def more_reports(self, name: str, count: int) -> Callable[[], bool]:
        """A condition: ``count`` more statuses of ``name`` came than now (time passed there)."""
        until = self.reports.get(name, 0) + count
        return lambda: self.reports.get(name, 0) >= until

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def observer():
    watcher = Observer()
    yield watcher
    watcher.close()


def start_all(params_file, log_dir) -> dict[str, NodeProcess]:
    return {name: NodeProcess(name, params_file, log_dir) for name in NODES}


def stop_all(processes: dict[str, NodeProcess]) -> None:
    codes = {name: process.stop() for name, process in processes.items()}
    for name, process in processes.items():
        assert "Traceback" not in process.output(), process.output()
        assert codes[name] == 0, (name, process.output())


def test_realtime_processes_run_and_command_zero_effort_on_timeout(tmp_path, observer):
    params = write_params(
        tmp_path / "realtime.yaml",
        {
            "/**": {"mode": "realtime", "control_period_s": 0.01},
            "trajectory": {"start_delay_s": 0.2, "ramp_s": 1.0, "wait_s": 30.0},
            "controller": {"timeout_s": 0.2},
        },
    )
    processes = start_all(params, tmp_path)
    try:
        # The loop runs: the mass is driven to the target and held there against k1.
        observer.wait_for(
            lambda: len(observer.efforts) > 100 and abs(observer.efforts[-1]) > 1.0,
            "the realtime loop to drive the plant",
        )
        # a status that is not ERROR (the start-up's zero efforts are a window behind) with a
        # loop rate; not OK alone: a loaded machine delivers a stale message now and then,
        # which puts that window's status at WARN; not how high the rate is either: that
        # is the machine's load
        observer.wait_for(
            lambda: (
                observer.statuses.get("controller: status", (2, "", {}))[0] < 2
                and "loop_rate_hz" in observer.statuses["controller: status"][2]
            ),
            "the controller to report a running loop and its rate",
        )
        assert processes["shaper"].stop() == 0
        observer.wait_for(
            lambda: observer.statuses["controller: status"][0] == 2,  # ERROR
            "the controller to report the timeout",
        )
        _, message, values = observer.statuses["controller: status"]
        assert "zero effort" in message
        assert int(values["zero_effort_steps"]) > 0
        timed_out = len(observer.efforts)
        observer.wait_for(lambda: len(observer.efforts) >= timed_out + 20, "efforts after it")
        assert all(u == 0.0 for u in observer.efforts[-10:])
        # The reference comes back: control resumes.
        processes["shaper"] = NodeProcess("shaper", params, tmp_path)
        back = len(observer.efforts)
        observer.wait_for(
            lambda: any(abs(u) > 1.0 for u in observer.efforts[back:]), "control to resume"
        )
    finally:
        stop_all(processes)


def test_lockstep_plant_waits_for_a_lost_controller_and_goes_on(tmp_path, observer):
    params = write_params(
        tmp_path / "lockstep.yaml",
        {"/**": {"mode": "lockstep"}, "plant": {"step_timeout_s": 0.3}},
    )
    processes = start_all(params, tmp_path)
    try:
        observer.wait_for(lambda: len(observer.truth_stamps) > 200, "lockstep steps")
        # a report after the controller's end (the plant also waited for it at the start)
        later = observer.more_reports("plant: status", 1)
        assert processes["controller"].stop() == 0
        observer.wait_for(
            lambda: later() and observer.statuses["plant: status"][1].startswith("waiting"),
            "the plant to report that it waits",
        )
        steps = observer.statuses["plant: status"][2]["steps"]
        # time passes in the plant (two more of its reports), and it takes no step: by its
        # own count (the truth messages still in flight on a loaded machine do not count)
        observer.wait_for(observer.more_reports("plant: status", 2), "the plant's reports")
        assert observer.statuses["plant: status"][2]["steps"] == steps, "stepped without effort"
        stalled = len(observer.truth_stamps)
        processes["controller"] = NodeProcess("controller", params, tmp_path)
        observer.wait_for(lambda: len(observer.truth_stamps) > stalled + 200, "lockstep to go on")
        stamps = observer.truth_stamps
        assert all(b - a == 1_000_000 for a, b in pairwise(stamps)), "a step was skipped"
        assert "waiting, state re-sent" in processes["plant"].output()
    finally:
        stop_all(processes)
