"""The crane while hoisting: a shaper that follows the cable length, on real MuJoCo runs.

The swing frequency is tied to the length by the pendulum law wn(L) = wn_0 sqrt(L_0 / L),
from one point: wn_0 at L_0 = 1 m, as the commissioning test identifies it from the
trolley (3.11 rad/s, zeta 0.009; the law alone gives 3.13). The same 1 m move is run
unshaped and shaped, and the residual payload swing is compared in one shared window.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from shaped_control.core.discrete import discretize, shape_signal
from shaped_control.core.shapers import design_shaper
from shaped_control.physics.mujoco_plant import MujocoPlant, shipped_model
from shaped_control.physics.runs import ramp, run_commands
from shaped_control.physics.swing import LengthFollowingShaper, residual_swing

DT_S = 0.001
WN_1M, ZETA = 3.112, 0.0087  # identified at 1 m (test/nodes/test_mujoco_crane.py)
T_S = np.arange(int(16.0 / DT_S)) * DT_S
MOVE = ramp(T_S, 0.5, 1.0, 1.0)
WINDOW = (T_S >= 5.0) & (T_S < 15.0)  # after every shaped move has ended


def swing(trolley: np.ndarray, length: np.ndarray) -> float:
    plant = MujocoPlant(
        shipped_model("crane"), ["trolley", "swing", "hoist"], ["trolley_servo", "hoist_servo"],
        DT_S, payload="payload",
    )  # fmt: skip
    plant.data.qpos[2] = length[0]  # start at rest at the first length
    mujoco.mj_forward(plant.model, plant.data)
    recorded = run_commands(plant, np.column_stack((trolley, length)), DT_S)
    return residual_swing(recorded.payload[:, :2], WINDOW)


def follow(name: str, length: np.ndarray) -> np.ndarray:
    shaper = LengthFollowingShaper(name, WN_1M, ZETA, length_m=1.0, dt_s=DT_S)
    return np.array([shaper.step(value, at) for value, at in zip(MOVE, length, strict=True)])


def test_at_a_constant_length_it_is_the_shaper_itself():
    offline = shape_signal(discretize(design_shaper("zvd", WN_1M, ZETA), DT_S), MOVE[:, None])
    assert np.max(np.abs(follow("zvd", np.ones_like(MOVE)) - offline[:, 0])) < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize(
    ("start_m", "end_m"), [(0.75, 0.75), (1.0, 1.0), (1.5, 1.5), (1.5, 0.75), (0.75, 1.5)]
)
def test_the_length_following_zv_keeps_the_swing_under_10_percent(start_m, end_m):
    # three lengths over 2:1, then hoisting 2:1 up and down during the move (over 2 s)
    length = start_m + (end_m - start_m) * np.clip((T_S - 0.5) / 2.0, 0.0, 1.0)
    unshaped = swing(MOVE, length)
    ratio = swing(follow("zv", length), length) / unshaped
    print(f"L {start_m}->{end_m} m: unshaped {unshaped:.4f} m, ZV following {ratio:.2%}")
    assert unshaped > 0.3
    assert ratio <= 0.10
