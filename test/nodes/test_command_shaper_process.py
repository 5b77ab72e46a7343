"""The command_shaper executable alone: --help, one-line refusals, the shipped params files."""

from __future__ import annotations

import importlib.util
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from builtin_interfaces.msg import Duration
from conftest import CONFIG
from node_helpers import WAIT_S, NodeProcess, write_params
from rclpy.context import Context
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.ros

ROBOTS = CONFIG / "robots"
COMMAND = [sys.executable, "-m", "shaped_control.nodes.command_shaper"]
PATIENCE_S = WAIT_S  # event waits: generous, a loaded machine is only slower


def run(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*COMMAND, *argv], capture_output=True, text=True, timeout=60, check=False
    )


def test_help_says_what_it_does_without_starting_ros():
    done = run("--help")
    assert done.returncode == 0
    assert "joint_trajectory" in done.stdout and "<joint>.wn_rad_s" in done.stdout


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"input": "commands"}, "error: command_shaper.joints=[] has 0 names: expected 1 to 64"),
        (
            {"joints": ["boom"], "sample_perod_s": 0.01},
            "error: command_shaper.sample_perod_s is not a parameter of command_shaper",
        ),
        (
            {"joints": ["boom"], "boom.wn_rad": 3.0},
            "error: command_shaper.boom.wn_rad is not a parameter of command_shaper",
        ),
        (
            {"joints": ["boom"], "boom.zeta": 2.0},
            "error: command_shaper.boom.zeta=2.0 is out of range: expected boom.zeta <= 0.999",
        ),
        (
            {"joints": ["boom"], "input": "twist"},
            "error: command_shaper.joints[0]='boom' is not an axis of a twist",
        ),
    ],
)
def test_bad_values_are_one_line_and_exit_2(tmp_path, values, message):
    params = write_params(tmp_path / "bad.yaml", {"command_shaper": values})
    done = run("--ros-args", "--params-file", str(params))
    assert done.returncode == 2, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and lines[0].startswith(message), done.stderr


class Client:
    """A node of the test's own, in a context of its own."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node("client", context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def until(self, done) -> None:
        deadline = time.monotonic() + PATIENCE_S
        while not done():
            assert time.monotonic() < deadline, "timed out waiting on DDS"
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def client():
    running = Client()
    yield running
    running.close()


def test_the_forward_joint_file_shapes_commands_in_realtime_alone(tmp_path: Path, client):
    shaper = NodeProcess("command_shaper", ROBOTS / "forward_joint.yaml", tmp_path)
    try:
        received: list[Float64MultiArray] = []
        client.node.create_subscription(
            Float64MultiArray, "/forward_position_controller/commands", received.append, 100
        )
        publisher = client.node.create_publisher(Float64MultiArray, "/command_shaper/commands", 10)
        client.until(lambda: publisher.get_subscription_count() > 0)
        publisher.publish(Float64MultiArray(data=[0.0]))
        client.until(lambda: len(received) > 3)
        publisher.publish(Float64MultiArray(data=[1.0]))
        client.until(lambda: received[-1].data[0] > 0.0)
        first = received[-1].data[0]
        assert 0.0 < first < 1.0  # shaped: not the step itself
        client.until(lambda: abs(received[-1].data[0] - 1.0) < 1e-9)
    finally:
        assert shaper.stop() == 0, shaper.output()


def test_the_arm_file_shapes_a_trajectory_for_the_controller(tmp_path: Path, client):
    shaper = NodeProcess("command_shaper", ROBOTS / "arm_jtc.yaml", tmp_path)
    try:
        received: list[JointTrajectory] = []
        client.node.create_subscription(
            JointTrajectory, "/joint_trajectory_controller/joint_trajectory", received.append, 10
        )
        publisher = client.node.create_publisher(
            JointTrajectory, "/command_shaper/joint_trajectory", 10
        )
        client.until(lambda: publisher.get_subscription_count() > 0)
        joints = [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        ]
        message = JointTrajectory(joint_names=joints)
        for k, seconds in enumerate((1, 2)):
            message.points.append(
                JointTrajectoryPoint(
                    positions=[0.1 * k * (j + 1) for j in range(6)],
                    time_from_start=Duration(sec=seconds),
                )
            )
        publisher.publish(message)
        client.until(lambda: received)
        out = received[0]
        assert out.joint_names == joints
        assert list(out.points[-1].positions) == list(message.points[-1].positions)
        assert len(out.points) > 400  # 2 s and the shapers, every 5 ms
    finally:
        assert shaper.stop() == 0, shaper.output()


def _launch_helpers():
    """test/test_launch_files.py, whose stand-ins for launch load a launch file here too."""
    path = Path(__file__).resolve().parents[1] / "test_launch_files.py"
    spec = importlib.util.spec_from_file_location("launch_file_helpers", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_the_launch_file_starts_the_command_shaper_with_an_installed_params_file(
    tmp_path: Path, client
):
    helpers = _launch_helpers()
    _, description = helpers.load("command_shaper.launch.py")
    context = helpers.defaults(description)
    assert Path(context["params_file"]) == ROBOTS / "arm_jtc.yaml"
    assert context["mode"] in helpers.declared(description)["mode"].kwargs["choices"]
    (node,) = helpers.nodes(description, context)
    assert (
        node.kwargs["executable"] == "command_shaper" and node.kwargs["package"] == "shaped_control"
    )
    assert "command_shaper" in helpers.executables()
    process = subprocess.Popen(
        [*COMMAND, *helpers.command(node, context)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:  # it runs, and waits for trajectories: its subscription is seen (not a wall time)
        publisher = client.node.create_publisher(
            JointTrajectory, "/command_shaper/joint_trajectory", 10
        )
        client.until(lambda: publisher.get_subscription_count() > 0)
        assert process.poll() is None
    finally:
        process.send_signal(signal.SIGINT)
        output = process.communicate(timeout=20)[0]
    assert process.returncode == 0, output
