"""The crane commissioned from the trolley alone, through the MuJoCo plant node and a bag.

An excitation (a 0.2 m move of the trolley's servo setpoint) runs through the node in
lockstep, a recorder records /joint_states and /payload/truth, the swing is identified
from the trolley's effort and position as read back from the bag, and is compared with
the frequency measured from the payload truth. ZV and ZVD shapers designed from it are
then run on the same 1 m move as unshaped, and the residual swing compared in one window.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from shaped_control.bag.joint_states import identification_signals, payload_offset, read_joint
from shaped_control.core.identify import MassModel, identify
from shaped_control.core.shapers import design_shaper
from shaped_control.nodes.mujoco_run import run_mujoco
from shaped_control.physics.mujoco_plant import MujocoPlant, shipped_model
from shaped_control.physics.runs import ramp, run_commands, shaped
from shaped_control.physics.swing import damped_frequency, dominant_mode, residual_swing

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DT_S = 0.001
EXCITATION_END_S = 1.5  # the 0.2 m move from 0.5 s to 1.5 s
TROLLEY_KG = 10.0  # the joint's own model (the trolley's mass in models/crane.xml)
SERVO_LIMIT_N = 400.0


def excitation(t_s: float) -> list[float]:
    return [float(ramp(np.array(t_s), 0.5, 1.0, 0.2)), 1.0]


def move_swing(shaper, window) -> float:
    plant = MujocoPlant(
        shipped_model("crane"), ["trolley", "swing", "hoist"], ["trolley_servo", "hoist_servo"],
        DT_S, payload="payload",
    )  # fmt: skip
    t_s = np.arange(int(16.0 / DT_S)) * DT_S
    trolley = shaped(shaper, ramp(t_s, 0.5, 1.0, 1.0), DT_S)
    recorded = run_commands(plant, np.column_stack((trolley, np.ones_like(t_s))), DT_S)
    return residual_swing(recorded.payload[:, :2], window(recorded.t_s))


def identify_command_wd(bag) -> float:
    """The damped frequency of the swing that ``shaped-control identify --joint`` finds."""
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control", "identify", str(bag), "--joint", "trolley",
         "--excitation-end", str(EXCITATION_END_S), "--umax", str(SERVO_LIMIT_N),
         "--max-wn", "20", "--no-plots", "--json"],
        capture_output=True, text=True, check=False, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "joint trolley's own model is unknown" in done.stderr
    (result,) = json.loads(done.stdout).values()
    # the structural mode the trolley's effort shows largest (as dominant_mode picks)
    mode = max(result["structural"], key=lambda m: m["signals"]["effort"]["amplitude"])
    return mode["wn_rad_s"] * (1.0 - mode["zeta"] ** 2) ** 0.5


def test_the_swing_is_identified_from_the_trolley_within_2_percent_and_shaped_away(tmp_path):
    bag = tmp_path / "excitation"
    run = run_mujoco({"duration_s": 26.0}, excitation, record_to=bag)
    assert run.fault is None and run.steps == 26_000
    trolley = read_joint(bag, "trolley")
    assert len(trolley.t_s) == 26_000
    signals = identification_signals(
        trolley, EXCITATION_END_S, umax_n=SERVO_LIMIT_N, mass=MassModel(TROLLEY_KG, 0.0, 0.0)
    )
    mode = dominant_mode(identify(signals, use=["effort", "x1"], max_wn_rad_s=20.0))
    t_s, swing = payload_offset(bag, "trolley")
    free = t_s > EXCITATION_END_S + 0.5
    truth_wd = damped_frequency(t_s[free], swing[free])
    identified_wd = mode.wn_rad_s * np.sqrt(1.0 - mode.zeta**2)
    error = identified_wd / truth_wd - 1.0
    print(f"identified wn {mode.wn_rad_s:.4f} rad/s zeta {mode.zeta:.4f}; truth wd {truth_wd:.4f}")
    assert abs(error) <= 0.02
    assert identify_command_wd(bag) == pytest.approx(truth_wd, rel=0.01)

    shapers = {name: design_shaper(name, mode.wn_rad_s, mode.zeta) for name in ("zv", "zvd")}
    start = 1.5 + max(s.duration_s for s in shapers.values()) + 0.5  # one window for all

    def window(t):
        return (t >= start) & (t < start + 10.0)

    unshaped = move_swing(None, window)
    for name, shaper in shapers.items():
        cut = 1.0 - move_swing(shaper, window) / unshaped
        print(f"{name}: delay {shaper.duration_s:.3f} s, residual swing cut {cut:.2%}")
        assert cut >= 0.90
