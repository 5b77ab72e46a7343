"""The arm through ROS: a user's JointTrajectory, the command shaper, the MuJoCo plant's follower.

A multi-point trajectory for the shoulder and the elbow is sent once to the plant's
~/joint_trajectory (unshaped) and once to the command shaper (per-joint ZV x ZV from a
params file, for the two swing modes that test/physics/test_arm.py identifies from the
shoulder: 3.464 rad/s, zeta 0.0040 and 3.519 rad/s, zeta 0.0258), whose shaped trajectory
goes to the plant's ~/joint_trajectory. Real nodes over DDS, lockstep; the residual payload
swing is compared in one shared window.
"""

from __future__ import annotations

import numpy as np
import pytest

from shaped_control.nodes.mujoco_run import ARM_PLANT, run_trajectories, write_shaper_params
from shaped_control.nodes.mujoco_run import joint_trajectory as trajectory
from shaped_control.physics.swing import residual_swing

pytestmark = [pytest.mark.ros, pytest.mark.slow]

JOINTS = ["shoulder", "elbow"]
ARM = {**ARM_PLANT, "duration_s": 13.0}
#: The user's move: from rest at t = 0.5 s, through a via point, to the goal (rad).
USER = trajectory(JOINTS, 0.5, [(0.0, [0.0, 0.0]), (1.0, [0.8, -0.6]), (2.0, [1.4, -1.2])])
GOAL = np.array([1.4, -1.2])
#: The arm's two swing modes (wn_rad_s, zeta) as test/physics/test_arm.py identifies them.
MODES = [(3.4636, 0.0040), (3.5189, 0.0258)]


def test_the_shaped_trajectory_cuts_the_arms_swing_by_80_percent_and_ends_on_the_goal(tmp_path):
    unshaped = run_trajectories(ARM, [(0.0, USER)])
    t_s = unshaped.run.history[:, 0]
    window = t_s >= 7.0  # after the longest shaped move (2.5 s + ZVD x ZVD 3.6 s), settled
    before = residual_swing(unshaped.payload[:, :2], window)
    assert before > 0.05
    for kind, needed in (("zv", 0.80), ("zvd", 0.90)):
        shaped = run_trajectories(
            ARM,
            [(0.0, USER)],
            shaper_params=write_shaper_params(tmp_path / f"{kind}.yaml", JOINTS, kind, MODES),
        )
        cut = 1.0 - residual_swing(shaped.payload[:, :2], window) / before
        print(f"arm through ROS: unshaped {before:.4f} m, {kind} x {kind} cut {cut:.1%}")
        assert cut >= needed
        final = np.array([shaped.run.column("position", joint)[-1] for joint in JOINTS])
        assert np.abs(final - GOAL).max() < 1e-3  # the follower's goal_tolerance
        assert shaped.status["at_goal"] and shaped.status["trajectories"] == 1
