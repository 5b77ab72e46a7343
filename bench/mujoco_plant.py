"""The MuJoCo plant node in a composed lockstep graph, against MuJoCo's own mj_step rate.

Ours: the crane (models/crane.xml) at 1 kHz through the mujoco_plant node and a commander
node answering every /joint_states with a command, on one context and one
EventsExecutor (``nodes/mujoco_run.py``), with and without a recorder of /joint_states
and /payload/truth; the quantity is the real-time factor (sim seconds per wall second).
The floor beside it: ``mj_step`` alone on the same model and timestep (no ROS, no
Python around a step but the loop), and the package's ROS-free wrapper
(``MujocoPlant.step`` with the joints read), both as real-time factors. Each run of ours
has a fresh context of its own, in the bench's process. The JointTrajectory input: the
plant follows a trajectory with its built-in follower and steps itself (at most
LOCKSTEP_BATCH steps per 1 ms turn: an RTF of 20 at most), no commander in the loop.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from bench.harness import Comparison

DT_S = 0.001


def _rtf(kind: str, steps: int, record: bool = False) -> tuple[float, dict[str, float]]:
    if kind == "trajectory":
        result = _followed(steps)
    else:
        result = _ours(steps, record) if kind == "ours" else _floor(steps, kind == "wrapper")
    return result["rtf"], {k: v for k, v in result.items() if k != "rtf"}


def comparisons(steps: int) -> list[Comparison]:
    """The composed run over ``steps`` steps of 1 ms, without and with recording."""
    floors = {
        "mj_step alone (floor)": lambda: _rtf("mj_step", steps),
        "MujocoPlant.step (no ROS)": lambda: _rtf("wrapper", steps),
    }
    return [
        Comparison(
            name="MuJoCo crane, composed lockstep, 1 kHz",
            unit="RTF",
            ours=lambda: _rtf("ours", steps),
            references=floors,
            target="RTF >= 3 (the floor beside it)",
            target_ratio=0.0,
            target_value=3.0,
            notes=f"{steps} steps: mujoco_plant + commander on one EventsExecutor",
        ),
        Comparison(
            name="MuJoCo crane, composed lockstep, 1 kHz, recorded",
            unit="RTF",
            ours=lambda: _rtf("ours", steps, record=True),
            references=floors,
            notes="with a recorder of /joint_states and /payload/truth",
        ),
        Comparison(
            name="MuJoCo crane, lockstep, JointTrajectory followed, 1 kHz",
            unit="RTF",
            ours=lambda: _rtf("trajectory", steps),
            references=floors,
            notes="input joint_trajectory: the plant's follower, 20 steps per 1 ms turn at most",
        ),
    ]


def _ours(steps: int, record: bool) -> dict[str, float]:
    from shaped_control.nodes.mujoco_run import run_mujoco

    with tempfile.TemporaryDirectory(prefix="bench-mujoco-") as folder:
        bag = Path(folder) / "run" if record else None
        run = run_mujoco({"duration_s": steps * DT_S}, lambda t: [0.2, 1.0], record_to=bag)
    return {"rtf": run.steps * DT_S / run.wall_s, "steps_per_s": run.steps / run.wall_s}


def _followed(steps: int) -> dict[str, float]:
    from shaped_control.nodes.mujoco_run import joint_trajectory, run_trajectories

    move = joint_trajectory(["trolley", "hoist"], 0.0, [(1.0, [0.2, 1.0])])
    run = run_trajectories({"duration_s": steps * DT_S}, [(0.0, move)]).run
    return {"rtf": run.steps * DT_S / run.wall_s, "steps_per_s": run.steps / run.wall_s}


def _floor(steps: int, wrapper: bool) -> dict[str, float]:
    import mujoco

    from shaped_control.physics.mujoco_plant import MujocoPlant, shipped_model

    plant = MujocoPlant(
        shipped_model("crane"), ["trolley", "swing", "hoist"], ["trolley_servo", "hoist_servo"],
        DT_S, payload="payload",
    )  # fmt: skip
    command = [0.2, 1.0]
    started = time.perf_counter()
    if wrapper:
        for _ in range(steps):
            plant.joints()
            plant.step(command)
    else:
        plant.data.ctrl[:] = command
        model, data = plant.model, plant.data
        for _ in range(steps):
            mujoco.mj_step(model, data)
    wall_s = time.perf_counter() - started
    return {"rtf": steps * DT_S / wall_s, "steps_per_s": steps / wall_s}
