"""How robust each shaper is on the MuJoCo crane: residual swing over payload mass and length.

Every shaper is designed once, at the commissioned point (the identified wn and zeta at
1 m and 5 kg), and the same 1 m move is run on cranes with other payload masses and cable
lengths, unshaped and through each shaper; the residual payload swing of each is given
as a fraction of the unshaped one on the same crane, in one shared window after the
longest shaped move. No ROS import.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from shaped_control.core.shapers import design_shaper
from shaped_control.physics.mujoco_plant import MujocoPlant, shipped_model
from shaped_control.physics.runs import ramp, run_commands, shaped
from shaped_control.physics.swing import residual_swing

CRANE_JOINTS = ("trolley", "swing", "hoist")
CRANE_ACTUATORS = ("trolley_servo", "hoist_servo")


def crane(dt_s: float, length_m: float = 1.0, payload_kg: float | None = None) -> MujocoPlant:
    """The shipped crane at rest with a cable of ``length_m`` (and another payload mass)."""
    plant = MujocoPlant(shipped_model("crane"), CRANE_JOINTS, CRANE_ACTUATORS, dt_s,
                        payload="payload")  # fmt: skip
    if payload_kg is not None:
        body = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, "payload")
        plant.model.body_mass[body] = payload_kg
    plant.data.qpos[2] = length_m
    mujoco.mj_forward(plant.model, plant.data)
    return plant


@dataclass(frozen=True)
class Robustness:
    """Residual swing per shaper (fraction of unshaped) on a grid of masses x lengths."""

    masses_kg: tuple[float, ...]
    lengths_m: tuple[float, ...]
    ratios: dict[str, np.ndarray]  # shaper name -> (masses, lengths)
    unshaped_m: np.ndarray  # (masses, lengths): the unshaped residual swing (m)
    window_s: tuple[float, float]

    def table(self) -> str:
        """A Markdown table: one row per (mass, length), one column per shaper (%)."""
        names = list(self.ratios)
        rows = ["| payload (kg) | cable (m) | unshaped (mm) | " + " | ".join(names) + " |",
                "|---|---|---|" + "---|" * len(names)]  # fmt: skip
        for i, mass in enumerate(self.masses_kg):
            for j, length in enumerate(self.lengths_m):
                cells = " | ".join(f"{100 * self.ratios[n][i, j]:.1f} %" for n in names)
                rows.append(f"| {mass:g} | {length:g} | {1e3 * self.unshaped_m[i, j]:.0f} | "
                            f"{cells} |")  # fmt: skip
        return "\n".join(rows)


def crane_robustness(
    wn_rad_s: float,
    zeta: float,
    *,
    masses_kg: Sequence[float],
    lengths_m: Sequence[float],
    shapers: Sequence[str] = ("zv", "zvd", "ei"),
    dt_s: float = 0.001,
) -> Robustness:
    """Run the grid (see the module docstring); each run lasts the window's end."""
    designs = {name: design_shaper(name, wn_rad_s, zeta) for name in shapers}
    start_s = 1.5 + max(shaper.duration_s for shaper in designs.values()) + 0.5
    window_s = (start_s, start_s + 7.0)
    t_s = np.arange(int(window_s[1] / dt_s)) * dt_s
    window = t_s >= start_s
    move = ramp(t_s, 0.5, 1.0, 1.0)
    shape = (len(masses_kg), len(lengths_m))
    ratios = {name: np.zeros(shape) for name in designs}
    unshaped = np.zeros(shape)
    for i, mass in enumerate(masses_kg):
        for j, length in enumerate(lengths_m):
            swings = {}
            for name, design in {"unshaped": None, **designs}.items():
                command = np.column_stack((shaped(design, move, dt_s), np.full_like(t_s, length)))
                recorded = run_commands(crane(dt_s, length, mass), command, dt_s)
                swings[name] = residual_swing(recorded.payload[:, :2], window)
            unshaped[i, j] = swings["unshaped"]
            for name in designs:
                ratios[name][i, j] = swings[name] / swings["unshaped"]
    return Robustness(tuple(masses_kg), tuple(lengths_m), ratios, unshaped, window_s)
