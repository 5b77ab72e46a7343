"""The mujoco_plant node over DDS: lockstep bit for bit, faults, bad input, realtime."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

from shaped_control.bag.joint_states import read_joint
from shaped_control.nodes import diagnostics
from shaped_control.nodes.mujoco_plant import MujocoPlantNode
from shaped_control.nodes.mujoco_run import Commander, run_mujoco
from shaped_control.nodes.params import values_as_overrides
from shaped_control.nodes.spin import RosProcess
from shaped_control.physics.mujoco_plant import shipped_model

pytestmark = pytest.mark.ros


def move(t_s: float) -> list[float]:
    return [0.3 * min(max(t_s - 0.2, 0.0), 1.0), 1.0]


def test_two_lockstep_runs_are_equal_bit_for_bit():
    values = {"duration_s": 2.0, "step_timeout_s": 60.0}  # a loaded machine's slow step: none
    first = run_mujoco(values, move)
    second = run_mujoco(values, move)
    assert first.steps == second.steps == 2000
    assert np.array_equal(first.history, second.history)
    assert first.column("position", "trolley")[-1] > 0.2  # it moved
    assert np.all(np.diff(first.history[:, 0]) > 0)
    assert first.status["steps"] == 2000 and first.status["dropped_wrong_length"] == 0
    assert first.status["step_timeouts"] == 0 and first.status["unstable"] is False


def test_a_control_period_of_several_physics_steps_runs(tmp_path):
    run = run_mujoco({"duration_s": 0.5, "control_period_s": 0.005, "timestep_s": 0.0005}, move)
    assert run.steps == 100 and run.history[1, 0] == pytest.approx(0.005)


def unstable_model(tmp_path):
    text = shipped_model("crane").read_text().replace('kp="4000" kv="600"', 'kp="1e12" kv="0"')
    text = text.replace('integrator="implicitfast"', 'integrator="Euler"')
    path = tmp_path / "unstable.xml"
    path.write_text(text.replace('forcerange="-400 400"', 'forcerange="-1e15 1e15"'))
    return path


def test_an_unstable_step_stops_the_plant_publishes_nothing_non_finite_and_the_bag_reads(tmp_path):
    plant = {"duration_s": 5.0, "model": str(unstable_model(tmp_path)), "control_period_s": 0.01,
             "timestep_s": 0.01}  # fmt: skip
    run = run_mujoco(plant, lambda t: [1.0, 1.0], record_to=tmp_path / "bag")
    assert run.fault is not None and "went unstable" in run.fault
    assert 1 <= run.steps < 500  # the state at t_0 went out, then the step blew up
    assert np.isfinite(run.history).all()
    assert run.status["unstable"] is True and run.status["steps"] == run.steps - 1
    recorded = read_joint(tmp_path / "bag", "trolley")
    assert len(recorded.t_s) == run.steps
    assert np.isfinite(recorded.position).all() and np.isfinite(recorded.effort).all()


def executable(*ros_args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "shaped_control.nodes.mujoco_plant", "--ros-args", *ros_args]
    return subprocess.run(command, capture_output=True, text=True, timeout=60, check=False)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["-p", "model:=/nonexistent/crane.xml"], "does not load: ParseXML: Error opening file"),
        (["-p", "joints:=trolley,bogus"], "the model has no joint named 'bogus'"),
        (["-p", "actuators:=winch"], "the model has no actuator named 'winch'"),
        (["-p", "timestep_s:=0.0003"], "timestep_s=0.0003 does not divide control_period_s"),
        (["-p", "command_interface:=effort"], "'trolley_servo' is not a motor"),
        (["-p", "modell:=crane"], "mujoco_plant.modell is not a parameter of mujoco_plant"),
        (
            [
                "-p",
                "model:=arm",
                "-p",
                "joints:=shoulder",
                "-p",
                "actuators:=shoulder_motor",
                "-p",
                "command_interface:=effort",
                "-p",
                "input:=joint_trajectory",
            ],
            "mujoco_plant.kp='' is invalid: expected 1 finite values >= 0",
        ),
        (["-p", "input:=trajectory"], "mujoco_plant.input"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, message):
    done = executable(*args)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0]


def test_a_model_that_is_not_xml_names_mujocos_reason(tmp_path):
    path = tmp_path / "not.xml"
    path.write_text("this is not MJCF")
    done = executable("-p", f"model:={path}")
    assert done.returncode == 2 and "does not load: XML parse error" in done.stderr


def realtime_run(command: list[float], done) -> MujocoPlantNode:
    """A realtime plant and a commander sending ``command``, spun until ``done(node)``."""
    process = RosProcess(["realtime"])
    try:
        given = values_as_overrides({"mode": "realtime"})
        node = process.add(
            MujocoPlantNode(context=process.context, parameter_overrides=given, record_history=True)
        )
        process.add(Commander(lambda t: command, context=process.context))
        deadline = time.monotonic() + 30.0
        process.spin(lambda: done(node) or time.monotonic() > deadline)
    finally:
        process.close()
    return node


def test_realtime_steps_on_the_wall_clock_with_the_latest_command():
    node = realtime_run([0.05, 1.0], lambda node: node.step_index >= 200)
    assert node.step_index >= 200
    history = np.array(node.history)
    assert np.all(np.diff(history[:, 0]) > 0)  # stamped by the wall clock, increasing
    assert history[-1, 1] > 0.0  # the trolley moved toward the commanded 0.05 m


def test_realtime_counts_a_command_of_the_wrong_length_and_warns_on_diagnostics():
    node = realtime_run([0.05], lambda node: node.drops["wrong_length"] >= 5)  # one value short
    level, _, values = node.status()
    assert values["dropped_wrong_length"] >= 5 and level == diagnostics.WARN
    assert abs(node.plant.joints().position[0]) < 1e-9  # the initial command held: nothing moved
