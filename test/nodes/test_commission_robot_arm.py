"""`commission --robot` end to end on the MuJoCo arm: commissioned from its shoulder alone.

Two processes over DDS, as a user runs them: the ``mujoco_plant`` node (the arm, its motors
on effort behind the built-in JointTrajectoryController-like follower, lockstep: it steps
itself, at 200 Hz: a
recorder in another process keeps up with it on two loaded cores) and ``shaped-control commission --robot --interface joint_trajectory``,
which sends one JointTrajectory per plan on the shoulder (the elbow held), records
/joint_states, identifies the payload's swing from the shoulder's effort and position (the
follower's own well-damped mode, larger just after the move, is not the one written),
writes the command shaper's params and verifies them on the same move in one window.
Checked: the frequency against the payload truth, the residual swing cut by the written
shaper (>= 80 %), the arm at the commanded position in that window (within the
follower's goal tolerance), the elbow held. Then the user's multi-point trajectory of
test_mujoco_arm.py is shaped by the commissioned mode on both joints and followed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from node_helpers import commission_plant

from shaped_control.bag.joint_states import read_joint
from shaped_control.config import ROS_PARAMETERS
from shaped_control.core.joint_shapers import COMMAND_SHAPER
from shaped_control.nodes.mujoco_run import ARM_PLANT, run_trajectories
from shaped_control.nodes.mujoco_run import joint_trajectory as trajectory
from shaped_control.physics.swing import residual_swing
from shaped_control.physics.verification import Window

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DT_S = 0.005  # the plant's control period (s); the plans are sampled at 0.01 s
SPAN, V_MAX, A_MAX = (-1.5, 1.5), 1.0, 2.0
#: The follower's goal_tolerance (rad): the largest final error that is the goal.
GOAL_TOLERANCE = 1e-3
PLANT_ARGS = [f"{name}:={value}" for name, value in ARM_PLANT.items()]


@pytest.fixture(scope="module")
def commissioned(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """One commissioning of the arm's shoulder: the summary the command printed."""
    out = tmp_path_factory.mktemp("arm")
    plant = ["mode:=lockstep", "input:=joint_trajectory", f"control_period_s:={DT_S}", *PLANT_ARGS]
    return commission_plant(
        plant,
        ["--interface", "joint_trajectory", "--controller", "mujoco_plant",
         "--joint", "shoulder", "--joints", "shoulder,elbow",
         "--span", *map(str, SPAN), "--max-velocity", str(V_MAX),
         "--max-acceleration", str(A_MAX), "--sample-period", "0.01",
         "--excitation-distance", "0.2", "--move-distance", "1.0", "--settle-s", "20",
         "--window-s", "8", "--umax", "300", "--max-wn", "20", "--out", str(out)],
    )  # fmt: skip


def test_the_arm_is_commissioned_from_its_shoulder_and_the_shaper_cuts_the_swing(commissioned):
    excitation, verification = commissioned["excitation"], commissioned["verification"]
    print(json.dumps({"excitation": excitation, "rows": verification["rows"]}, indent=1))
    mode = excitation["identified"]
    assert 3.3 < mode["wn_rad_s"] < 3.7 and mode["zeta"] < 0.05  # the swing, not the follower
    assert abs(excitation["wd_error"]) <= 0.02
    rows = {row["run"]: row for row in verification["rows"]}
    assert rows["zvd"]["reduction"] >= 0.80 and rows["zvd"]["delay_s"] > 0.0
    assert verification["signal"].startswith("payload horizontal position (truth)")

    # the arm at the commanded position through the written shaper's window, the elbow held
    bag, goal = verification["bag"], verification["move"]["to"]
    shoulder, elbow = read_joint(bag, "shoulder"), read_joint(bag, "elbow")
    window = Window(verification["window"]["offset_s"], verification["window"]["length_s"])
    inside = window.mask(shoulder.t_s, verification["starts_s"]["zvd"])
    error = np.abs(shoulder.position[inside] - goal)
    last = shoulder.t_s[inside] >= shoulder.t_s[inside][-1] - 0.1  # where the arm rests
    print(f"zvd window: shoulder error mean {error.mean():.2e}, max {error.max():.2e}, "
          f"last 0.1 s max {error[last].max():.2e} rad")  # fmt: skip
    assert error[last].max() < GOAL_TOLERANCE  # the follower's at_goal, before the return
    assert np.abs(elbow.position - elbow.position[0]).max() < 0.02


#: The user's move of test_mujoco_arm.py: through a via point to the goal (rad).
JOINTS = ["shoulder", "elbow"]
USER = trajectory(JOINTS, 0.5, [(0.0, [0.0, 0.0]), (1.0, [0.8, -0.6]), (2.0, [1.4, -1.2])])
GOAL = np.array([1.4, -1.2])


def both_joints(params_file: str, out: Path) -> Path:
    """The commissioned params file, its shoulder's shaper on the elbow too, lockstep."""
    text = yaml.safe_load(Path(params_file).read_text())
    section = text[COMMAND_SHAPER][ROS_PARAMETERS]
    section["elbow"] = dict(section["shoulder"])  # the payload's swing: one mode for both
    section["mode"] = "lockstep"
    out.write_text(yaml.safe_dump(text))
    return out


def test_the_users_trajectory_shaped_by_the_commissioned_file_ends_on_the_goal(
    commissioned, tmp_path
):
    arm = {**ARM_PLANT, "duration_s": 13.0}
    unshaped = run_trajectories(arm, [(0.0, USER)])
    window = unshaped.run.history[:, 0] >= 7.0  # as test_mujoco_arm.py
    before = residual_swing(unshaped.payload[:, :2], window)
    params = both_joints(commissioned["commissioned"]["params_file"], tmp_path / "both.yaml")
    shaped = run_trajectories(arm, [(0.0, USER)], shaper_params=params)
    cut = 1.0 - residual_swing(shaped.payload[:, :2], window) / before
    final = np.array([shaped.run.column("position", joint)[-1] for joint in JOINTS])
    print(f"user's trajectory: unshaped {before:.4f} m, commissioned zvd cut {cut:.1%}, "
          f"final error {np.abs(final - GOAL).max():.2e} rad")  # fmt: skip
    assert cut >= 0.80
    assert np.abs(final - GOAL).max() < GOAL_TOLERANCE
    assert shaped.status["at_goal"] and shaped.status["trajectories"] == 1
