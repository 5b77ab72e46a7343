"""The ROS-free MuJoCo plant: loading, the names it checks, the timestep rule, faults."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shaped_control.core.errors import ConfigError
from shaped_control.physics.mujoco_plant import (
    CommandInterface,
    ModelError,
    MujocoPlant,
    UnstableError,
    shipped_model,
    substeps_of,
)

CRANE = {"joints": ["trolley", "swing", "hoist"], "actuators": ["trolley_servo", "hoist_servo"]}


def crane(control_period_s=0.001, **kwargs) -> MujocoPlant:
    return MujocoPlant(
        shipped_model("crane"),
        control_period_s=control_period_s,
        payload="payload",
        **CRANE,
        **kwargs,
    )


def test_the_crane_starts_at_its_keyframe_and_holds_a_command_for_a_period():
    plant = crane(0.004, timestep_s=0.001)
    assert plant.substeps == 4
    assert plant.initial_command().tolist() == [0.0, 1.0]  # the hoist holds 1 m
    start = plant.joints()
    assert start.position.tolist() == [0.0, 0.0, 1.0]
    assert plant.payload().position.tolist() == pytest.approx([0.0, 0.0, -1.0])
    plant.step([0.1, 1.0])
    assert plant.time_s == pytest.approx(0.004)
    after = plant.joints()
    assert after.velocity[0] > 0.0 and after.effort[0] > 0.0  # the servo pushes the trolley on


def test_the_arm_loads_with_motors_for_effort_commands():
    plant = MujocoPlant(
        shipped_model("arm"),
        ["shoulder", "elbow"],
        ["shoulder_motor", "elbow_motor"],
        0.001,
        interface=CommandInterface.EFFORT,
        payload="payload",
    )
    plant.step([5.0, 0.0])
    assert plant.joints().effort.tolist() == pytest.approx([5.0, 0.0])


def test_a_model_that_does_not_load_gives_mujocos_reason_on_one_line(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><joint type='bogus'/></body></worldbody></mujoco>")
    with pytest.raises(
        ModelError, match="does not load: XML Error: invalid keyword: 'bogus'"
    ) as info:
        MujocoPlant(bad, ["a"], ["b"], 0.001)
    assert "\n" not in str(info.value)
    with pytest.raises(ModelError, match="Error opening file"):
        MujocoPlant(tmp_path / "missing.xml", ["a"], ["b"], 0.001)


def test_missing_joints_and_actuators_are_named():
    with pytest.raises(
        ModelError, match=r"no joint named 'bogus': it has 'trolley', 'swing', 'hoist'"
    ):
        MujocoPlant(shipped_model("crane"), ["trolley", "bogus"], ["trolley_servo"], 0.001)
    with pytest.raises(ModelError, match=r"no actuator named 'winch', 'x'"):
        MujocoPlant(shipped_model("crane"), ["trolley"], ["winch", "x"], 0.001)
    with pytest.raises(ModelError, match=r"no body named 'hook'"):
        MujocoPlant(shipped_model("crane"), ["trolley"], ["trolley_servo"], 0.001, payload="hook")


def test_the_command_interface_must_match_the_actuators():
    with pytest.raises(ModelError, match="'trolley_servo' is not a motor"):
        crane(interface=CommandInterface.EFFORT)


@pytest.mark.parametrize("timestep_s", [0.0003, 0.002, 0.0015])
def test_a_timestep_that_does_not_divide_the_control_period_is_refused(timestep_s):
    with pytest.raises(ConfigError, match=rf"timestep_s={timestep_s!r} does not divide"):
        crane(0.001, timestep_s=timestep_s)


def test_substeps_are_whole_numbers_of_timesteps():
    assert substeps_of(0.001, 0.0001) == 10
    assert substeps_of(0.01, 0.002) == 5
    with pytest.raises(ConfigError, match=r"timestep_s=0\.0 is invalid"):
        substeps_of(0.001, 0.0)


def test_a_command_of_the_wrong_length_or_not_finite_is_refused_before_stepping():
    plant = crane()
    with pytest.raises(ConfigError, match="has 1 values: expected 2"):
        plant.step([0.0])
    with pytest.raises(ConfigError, match="is not finite"):
        plant.step([np.nan, 1.0])
    assert plant.time_s == 0.0


def unstable_model(tmp_path: Path) -> Path:
    text = shipped_model("crane").read_text()
    text = text.replace('kp="4000" kv="600"', 'kp="1e12" kv="0"').replace(
        'integrator="implicitfast"', 'integrator="Euler"'
    )
    path = tmp_path / "unstable.xml"
    path.write_text(text.replace('forcerange="-400 400"', 'forcerange="-1e15 1e15"'))
    return path


def test_an_unstable_step_raises_and_says_mujocos_reason(tmp_path):
    plant = MujocoPlant(unstable_model(tmp_path), **CRANE, control_period_s=0.01,
                        timestep_s=0.01)  # fmt: skip
    with pytest.raises(UnstableError, match="the physics went unstable in the step from t="):
        for _ in range(1000):
            plant.step([1.0, 1.0])
