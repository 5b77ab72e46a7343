#!/usr/bin/env python3
"""The README's MuJoCo figures and numbers, from real runs: the crane and the arm commissioned.

1. Crane: a 0.2 m excitation of the trolley runs through the mujoco_plant node in lockstep
   and is recorded; the swing is identified from the trolley's effort and position read
   back from the bag, and checked against the payload truth; ZV and ZVD from it run the
   same 1 m move as unshaped (one shared window).
2. Hoisting (offline, physics/swing): the length-following ZV at 0.75, 1 and 1.5 m, and
   while hoisting 2:1 (test/nodes/test_mujoco_hoisting.py runs it through ROS).
3. Arm: the two swing modes identified from the shoulder of an offline unshaped run; the
   user's multi-point JointTrajectory then runs through ROS: straight to the mujoco_plant's
   follower (unshaped), and through the command shaper (ZV x ZV, ZVD x ZVD per joint from
   a params file) into it. The figure shows the runs through ROS.
4. Robustness: the crane's residual swing per shaper over payload mass and cable length,
   each shaper designed once at the commissioned point.

Writes crane.png, hoisting.png, arm.png, robustness.png (a heat map per shaper),
robustness.md (the table) and numbers.json to runs/<UTC time>-mujoco/ (or --out, e.g.
docs/figures/mujoco for the docs). Run with the project's environment:
``source scripts/env.sh && python scripts/mujoco_figures.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from shaped_control.bag.joint_states import (
    JointSeries,
    identification_signals,
    payload_offset,
    read_joint,
)
from shaped_control.core.identify import MassModel, identify
from shaped_control.core.shapers import Shaper, convolve_shapers, design_shaper
from shaped_control.nodes.mujoco_run import (
    ARM_PLANT,
    FollowedRun,
    joint_trajectory,
    run_mujoco,
    run_trajectories,
    write_shaper_params,
)
from shaped_control.physics.follower import PidGains, TrajectoryFollower
from shaped_control.physics.mujoco_plant import CommandInterface, MujocoPlant, shipped_model
from shaped_control.physics.robustness import Robustness, crane_robustness
from shaped_control.physics.robustness import crane as robust_crane
from shaped_control.physics.runs import Recorded, ramp, run_commands, run_followed, shaped
from shaped_control.physics.swing import (
    LengthFollowingShaper,
    damped_frequency,
    dominant_mode,
    residual_swing,
)

ROOT = Path(__file__).resolve().parents[1]
DT_S = 0.001
MASSES_KG = (2.5, 5.0, 10.0)
LENGTHS_M = (0.75, 1.0, 1.25, 1.5)
MOVE_S = 16.0
SHAPERS = ("zv", "zvd")


def crane(length_m: float = 1.0) -> MujocoPlant:
    """The shipped crane at rest with a cable of ``length_m``."""
    return robust_crane(DT_S, length_m)


def commission_crane(out: Path) -> dict:
    """Excite, record, identify from the trolley, check against the truth."""
    bag = out / "crane_excitation"
    started = time.monotonic()
    run = run_mujoco(
        {"duration_s": 26.0}, lambda t: [float(ramp(np.array(t), 0.5, 1.0, 0.2)), 1.0],
        record_to=bag,
    )  # fmt: skip
    wall_s = time.monotonic() - started
    signals = identification_signals(
        read_joint(bag, "trolley"), 1.5, umax_n=400.0, mass=MassModel(10.0, 0.0, 0.0)
    )
    mode = dominant_mode(identify(signals, use=["effort", "x1"], max_wn_rad_s=20.0))
    t_s, swing = payload_offset(bag, "trolley")
    truth_wd = damped_frequency(t_s[t_s > 2.0], swing[t_s > 2.0])
    wd = mode.wn_rad_s * np.sqrt(1.0 - mode.zeta**2)
    return {"wn_rad_s": mode.wn_rad_s, "zeta": mode.zeta, "wd_rad_s": wd,
            "truth_wd_rad_s": truth_wd, "error": wd / truth_wd - 1.0,
            "pendulum_rad_s": float(np.sqrt(9.81)), "steps": run.steps,
            "wall_s": wall_s}  # fmt: skip


def crane_moves(wn: float, zeta: float) -> tuple[dict, dict]:
    """Unshaped, ZV and ZVD on one 1 m move; swings in one shared window."""
    t_s = np.arange(int(MOVE_S / DT_S)) * DT_S
    shapers = {name: design_shaper(name, wn, zeta) for name in SHAPERS}
    start = 1.5 + max(s.duration_s for s in shapers.values()) + 0.5
    window = (t_s >= start) & (t_s < start + 10.0)
    curves, numbers = {}, {"window_s": [start, start + 10.0]}
    for name, shaper in {"unshaped": None, **shapers}.items():
        trolley = shaped(shaper, ramp(t_s, 0.5, 1.0, 1.0), DT_S)
        recorded = run_commands(crane(), np.column_stack((trolley, np.ones_like(t_s))), DT_S)
        curves[name] = (t_s, recorded.payload[:, 0] - recorded.position[:, 0])
        numbers[name] = {"residual_m": residual_swing(recorded.payload[:, :2], window),
                         "delay_s": 0.0 if shaper is None else shaper.duration_s}  # fmt: skip
    for name in SHAPERS:
        numbers[name]["cut"] = 1.0 - numbers[name]["residual_m"] / numbers["unshaped"]["residual_m"]
    return numbers, curves


def hoisting(wn: float, zeta: float) -> tuple[dict, dict]:
    """The length-following ZV at three lengths and while hoisting, against unshaped."""
    t_s = np.arange(int(MOVE_S / DT_S)) * DT_S
    move = ramp(t_s, 0.5, 1.0, 1.0)
    window = (t_s >= 5.0) & (t_s < 15.0)
    numbers, curves = {}, {}
    for start_m, end_m in ((0.75, 0.75), (1.0, 1.0), (1.5, 1.5), (1.5, 0.75), (0.75, 1.5)):
        length = start_m + (end_m - start_m) * np.clip((t_s - 0.5) / 2.0, 0.0, 1.0)
        follower = LengthFollowingShaper("zv", wn, zeta, length_m=1.0, dt_s=DT_S)
        trolley = np.array([follower.step(v, at) for v, at in zip(move, length, strict=True)])
        label = f"{start_m:g} m" if start_m == end_m else f"{start_m:g} -> {end_m:g} m"
        swings = {}
        for kind, command in (("unshaped", move), ("ZV following", trolley)):
            recorded = run_commands(crane(start_m), np.column_stack((command, length)), DT_S)
            swings[kind] = residual_swing(recorded.payload[:, :2], window)
            curves[(label, kind)] = (t_s, recorded.payload[:, 0] - recorded.position[:, 0])
        numbers[label] = {**swings, "ratio": swings["ZV following"] / swings["unshaped"]}
    return numbers, curves


ARM_GAINS = [PidGains(600.0, 60.0, effort_limit=300.0), PidGains(300.0, 30.0, effort_limit=200.0)]
ARM_POINTS = ([0.5, 1.5, 2.5], np.array([[0.0, 0.0], [0.8, -0.6], [1.4, -1.2]]))


def arm_run(shaper: Shaper | None, steps: int) -> Recorded:
    """The arm following the user's trajectory, shaped per joint by ``shaper`` (None: as is)."""
    plant = MujocoPlant(shipped_model("arm"), ["shoulder", "elbow"],
                        ["shoulder_motor", "elbow_motor"], DT_S,
                        interface=CommandInterface.EFFORT, payload="payload")  # fmt: skip
    t_s = np.arange(steps) * DT_S
    user = TrajectoryFollower(ARM_GAINS, DT_S)
    user.set_trajectory(*ARM_POINTS)
    follower = TrajectoryFollower(ARM_GAINS, DT_S)
    follower.set_trajectory(t_s, shaped(shaper, np.array([user.desired(t)[0] for t in t_s]), DT_S))
    return run_followed(plant, follower, steps, 2)


def arm() -> dict:
    """Identify the arm's swing modes from the shoulder, shape, follow, compare (offline)."""
    steps = int(17.0 / DT_S)
    unshaped = arm_run(None, steps)
    series = JointSeries("shoulder", unshaped.t_s, unshaped.position[:, 0], np.zeros(steps),
                         unshaped.effort[:, 0])  # fmt: skip
    modes = identify(identification_signals(series, 2.6), max_wn_rad_s=20.0).structural
    window = unshaped.t_s >= 8.0
    before = residual_swing(unshaped.payload[:, :2], window)
    numbers = {"modes": [[m.wn_rad_s, m.zeta] for m in modes], "unshaped_m": before}
    for name in SHAPERS:
        shaper = convolve_shapers(*(design_shaper(name, m.wn_rad_s, m.zeta) for m in modes))
        after = arm_run(shaper, steps)
        numbers[name] = {
            "delay_s": shaper.duration_s,
            "cut": 1.0 - residual_swing(after.payload[:, :2], window) / before,
            "final_error_rad": float(np.abs(after.position[-1, :2] - ARM_POINTS[1][-1]).max()),
        }
    return numbers


ARM_JOINTS = ["shoulder", "elbow"]
ARM = {**ARM_PLANT, "duration_s": 13.0}
ARM_WINDOW_S = (7.0, 13.0)  # after the longest shaped move (2.5 s + ZVD x ZVD 3.6 s)


def arm_ros(modes: list[list[float]], out: Path) -> tuple[dict, dict]:
    """The user's trajectory through ROS: to the plant, and through the command shaper."""
    points = [(t - 0.5, p) for t, p in zip(ARM_POINTS[0], ARM_POINTS[1].tolist(), strict=True)]
    user = joint_trajectory(ARM_JOINTS, 0.5, points)
    runs = {"unshaped": run_trajectories(ARM, [(0.0, user)])}
    for name in SHAPERS:
        params = write_shaper_params(out / f"arm_{name}.yaml", ARM_JOINTS, name,
                                     [(wn, zeta) for wn, zeta in modes])  # fmt: skip
        runs[f"{name} x {name}"] = run_trajectories(ARM, [(0.0, user)],
                                                    shaper_params=params)  # fmt: skip
    window = runs["unshaped"].run.history[:, 0] >= ARM_WINDOW_S[0]
    before = residual_swing(runs["unshaped"].payload[:, :2], window)
    numbers: dict = {"window_s": ARM_WINDOW_S, "unshaped_m": before}
    for label, run in runs.items():
        numbers[label] = {
            "residual_m": residual_swing(run.payload[:, :2], window),
            "cut": 1.0 - residual_swing(run.payload[:, :2], window) / before,
            "goal_error_rad": run.status["goal_error"], "at_goal": run.status["at_goal"],
            "wall_s": run.run.wall_s,
        }  # fmt: skip
    return numbers, runs


def robustness(wn: float, zeta: float) -> Robustness:
    """Residual swing per shaper over payload mass and cable length (physics/robustness)."""
    return crane_robustness(wn, zeta, masses_kg=MASSES_KG, lengths_m=LENGTHS_M, dt_s=DT_S)


def _crane_figure(out: Path, moves: tuple) -> None:
    figure = Figure(figsize=(9, 4))
    axes = figure.subplots()
    for name, (t, swing) in moves[1].items():
        delay = moves[0][name]["delay_s"]
        axes.plot(t, swing, label=f"{name} (delay {delay:.2f} s)", linewidth=0.9)
    axes.axvspan(*moves[0]["window_s"], color="grey", alpha=0.15, label="shared window")
    axes.set(xlabel="t (s)", ylabel="payload x - trolley x (m)", title="Crane, 1 m move")
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(out / "crane.png", dpi=110)


def _hoisting_figure(out: Path, hoist: tuple) -> None:
    figure = Figure(figsize=(10, 6))
    grid = figure.subplots(len(hoist[0]), 1, sharex=True)
    for axes, label in zip(grid, hoist[0], strict=True):
        for kind in ("unshaped", "ZV following"):
            t, swing = hoist[1][(label, kind)]
            axes.plot(t, swing, linewidth=0.8, label=kind)
        axes.axvspan(5.0, 15.0, color="grey", alpha=0.15)  # the shared window
        axes.set_ylabel(label, fontsize=8)
    grid[0].legend(fontsize=8)
    grid[-1].set_xlabel("t (s)")
    figure.suptitle("Crane hoisting: payload x - trolley x (m); shared window shaded")
    figure.savefig(out / "hoisting.png", dpi=110)


def _arm_figure(out: Path, runs: dict[str, FollowedRun]) -> None:
    """The payload's distance from where it hangs at the goal (its mean in the window)."""
    figure = Figure(figsize=(9, 4))
    axes = figure.subplots()
    for name, run in runs.items():
        t_s = run.run.history[:, 0]
        window = t_s >= ARM_WINDOW_S[0]
        offset = run.payload[:, :2] - run.payload[window, :2].mean(axis=0)
        axes.plot(t_s, np.linalg.norm(offset, axis=1), label=name, linewidth=0.9)
    axes.axvspan(*ARM_WINDOW_S, color="grey", alpha=0.15, label="shared window")
    axes.set(xlabel="t (s)", ylabel="payload's distance from its rest at the goal (m)",
             title="Arm through ROS: user -> command shaper -> mujoco_plant")  # fmt: skip
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(out / "arm.png", dpi=110)


def _robustness_figure(out: Path, robust: Robustness) -> None:
    """One heat map per shaper: residual swing (% of unshaped) over mass x length."""
    names = list(robust.ratios)
    figure = Figure(figsize=(4 * len(names), 4.2))
    grid = figure.subplots(1, len(names), sharey=True)
    figure.subplots_adjust(left=0.06, right=0.98, bottom=0.15, top=0.82)
    top = max(100.0 * float(ratio.max()) for ratio in robust.ratios.values())
    for axes, name in zip(grid, names, strict=True):
        values = 100.0 * robust.ratios[name]
        image = axes.imshow(values, origin="lower", cmap="viridis", vmin=0.0, vmax=top,
                            aspect="auto")  # fmt: skip
        for (i, j), value in np.ndenumerate(values):
            axes.text(j, i, f"{value:.1f}", ha="center", va="center", fontsize=8,
                      color="white" if value < 0.6 * top else "black")  # fmt: skip
        axes.set_xticks(range(len(robust.lengths_m)), [f"{v:g}" for v in robust.lengths_m])
        axes.set_yticks(range(len(robust.masses_kg)), [f"{v:g}" for v in robust.masses_kg])
        axes.set(xlabel="cable length (m)", title=name.upper())
    grid[0].set_ylabel("payload mass (kg)")
    figure.colorbar(image, ax=list(grid), label="residual swing, % of unshaped")
    figure.suptitle("Crane robustness: each shaper designed once at 5 kg, 1 m")
    figure.savefig(out / "robustness.png", dpi=110)


def main(argv: list[str]) -> int:
    """Run everything, write the figures and numbers.json; print the numbers."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="output folder")
    options = parser.parse_args(argv)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    out = options.out or ROOT / "runs" / f"{stamp}-mujoco"
    out.mkdir(parents=True, exist_ok=True)
    found = commission_crane(out)
    moves = crane_moves(found["wn_rad_s"], found["zeta"])
    hoist = hoisting(found["wn_rad_s"], found["zeta"])
    arm_numbers = arm()
    arm_through_ros, arm_runs = arm_ros(arm_numbers["modes"], out)
    robust = robustness(found["wn_rad_s"], found["zeta"])
    _crane_figure(out, moves)
    _hoisting_figure(out, hoist)
    _arm_figure(out, arm_runs)
    _robustness_figure(out, robust)
    table = {name: ratio.tolist() for name, ratio in robust.ratios.items()}
    numbers = {"crane_identified": found, "crane_moves": moves[0], "hoisting": hoist[0],
               "arm_offline": arm_numbers, "arm_through_ros": arm_through_ros,
               "robustness": {"masses_kg": robust.masses_kg, "lengths_m": robust.lengths_m,
                              "window_s": robust.window_s, "ratio": table,
                              "unshaped_m": robust.unshaped_m.tolist()}}  # fmt: skip
    (out / "robustness.md").write_text(robust.table() + "\n", encoding="utf-8")
    (out / "numbers.json").write_text(json.dumps(numbers, indent=2) + "\n", encoding="utf-8")
    print(json.dumps(numbers, indent=2))
    print(f"figures and numbers: {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
