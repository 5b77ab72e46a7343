"""The arm: a user's multi-point trajectory for two joints, shaped per joint and followed.

The swing modes are identified from the shoulder's effort and position of an unshaped run
(two close modes: the payload swings in two directions, coupled differently to the arm);
each joint's dense trajectory goes through a streaming shaper for both modes, and the
JointTrajectoryController-like PID follower tracks it.
"""

from __future__ import annotations

import numpy as np
import pytest

from shaped_control.bag.joint_states import JointSeries, identification_signals
from shaped_control.core.identify import identify
from shaped_control.core.shapers import convolve_shapers, design_shaper
from shaped_control.physics.follower import PidGains, TrajectoryFollower
from shaped_control.physics.mujoco_plant import CommandInterface, MujocoPlant, shipped_model
from shaped_control.physics.runs import Recorded, run_followed, shaped
from shaped_control.physics.swing import residual_swing

pytestmark = pytest.mark.slow

DT_S = 0.001
JOINTS = ["shoulder", "elbow"]
GAINS = [PidGains(600.0, 60.0, effort_limit=300.0), PidGains(300.0, 30.0, effort_limit=200.0)]
TIMES_S = [0.5, 1.5, 2.5]  # the user's points: start, via, goal (rad)
POINTS = np.array([[0.0, 0.0], [0.8, -0.6], [1.4, -1.2]])
STEPS = int(17.0 / DT_S)
T_S = np.arange(STEPS) * DT_S
GOAL_TOLERANCE_RAD = 1e-3


def run(shaper) -> Recorded:
    plant = MujocoPlant(
        shipped_model("arm"), JOINTS, ["shoulder_motor", "elbow_motor"], DT_S,
        interface=CommandInterface.EFFORT, payload="payload",
    )  # fmt: skip
    user = TrajectoryFollower(GAINS, DT_S)
    user.set_trajectory(TIMES_S, POINTS)
    dense = np.array([user.desired(t)[0] for t in T_S])
    follower = TrajectoryFollower(GAINS, DT_S)
    follower.set_trajectory(T_S, shaped(shaper, dense, DT_S))
    return run_followed(plant, follower, STEPS, len(JOINTS))


def test_the_shaped_trajectory_cuts_the_swing_by_80_percent_and_ends_on_the_goal():
    unshaped = run(None)
    series = JointSeries(
        "shoulder", unshaped.t_s, unshaped.position[:, 0], np.zeros(STEPS), unshaped.effort[:, 0]
    )
    found = identify(identification_signals(series, TIMES_S[-1] + 0.1), max_wn_rad_s=20.0)
    modes = found.structural
    assert len(modes) == 2 and all(3.3 < m.wn_rad_s < 3.7 for m in modes)  # sqrt(9.81/0.8)=3.50
    window = T_S >= 8.0  # after the longest shaped trajectory (2.5 + 3.6 s) and the settling
    before = residual_swing(unshaped.payload[:, :2], window)
    for name, needed in (("zv", 0.80), ("zvd", 0.90)):
        shaper = convolve_shapers(*(design_shaper(name, m.wn_rad_s, m.zeta) for m in modes))
        after = run(shaper)
        cut = 1.0 - residual_swing(after.payload[:, :2], window) / before
        print(f"{name} x {name}: delay {shaper.duration_s:.3f} s, swing cut {cut:.1%}")
        assert cut >= needed
        assert np.abs(after.position[-1, :2] - POINTS[-1]).max() < GOAL_TOLERANCE_RAD
