"""The crane hoisting through ROS: the cable length changed by a command during the run.

The mujoco_plant node runs the crane in lockstep; a commander sends each step's
Float64MultiArray [trolley setpoint, cable length] to ~/commands: the hoist servo takes the
cable from 1 m to the final length while the trolley moves 1 m. The trolley command goes
through physics/swing's LengthFollowingShaper (the command shaper node has no cable length
input): ZV, its frequency tied to the length by the pendulum law wn(L) = wn_0 sqrt(L_0 / L)
from the one point commissioned from the trolley (wn_0 = 3.112 rad/s, zeta 0.0087 at
L_0 = 1 m, test/nodes/test_mujoco_crane.py), fed the commanded length (assumed, not
measured: the stiff hoist servo tracks it). The same move runs unshaped.
"""

from __future__ import annotations

import numpy as np
import pytest

from shaped_control.nodes.mujoco_run import run_mujoco
from shaped_control.physics.swing import LengthFollowingShaper, residual_swing

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DT_S = 0.001
WN_1M, ZETA = 3.112, 0.0087
DURATION_S = 12.0


def length_at(t_s: float, end_m: float) -> float:
    """From 1 m to ``end_m`` over 2 s from t = 0.5 s."""
    return 1.0 + (end_m - 1.0) * min(max((t_s - 0.5) / 2.0, 0.0), 1.0)


def move(t_s: float) -> float:
    return min(max(t_s - 0.5, 0.0), 1.0)  # 1 m at 1 m/s from t = 0.5 s


def swing(end_m: float, follow: bool) -> float:
    shaper = LengthFollowingShaper("zv", WN_1M, ZETA, length_m=1.0, dt_s=DT_S)

    def schedule(t_s: float) -> list[float]:
        length = length_at(t_s, end_m)
        return [shaper.step(move(t_s), length) if follow else move(t_s), length]

    run = run_mujoco({"duration_s": DURATION_S}, schedule)
    assert run.fault is None and run.steps == round(DURATION_S / DT_S)
    hoist = run.column("position", "hoist")
    assert abs(hoist[-1] - end_m) < 1e-3  # the cable length changed during the run
    # the payload's horizontal offset from the trolley, from the joints: L sin(swing)
    offset = hoist * np.sin(run.column("position", "swing"))
    return residual_swing(offset[:, None], run.history[:, 0] >= 5.0)


@pytest.mark.parametrize("end_m", [0.75, 1.25, 1.5])
def test_a_length_following_zv_keeps_the_swing_under_10_percent_while_hoisting(end_m):
    unshaped, followed = swing(end_m, follow=False), swing(end_m, follow=True)
    print(f"hoisting 1 -> {end_m} m: unshaped {unshaped:.4f} m, ZV following "
          f"{followed / unshaped:.2%}")  # fmt: skip
    assert unshaped > 0.1
    assert followed <= 0.10 * unshaped
