"""Open-loop and followed runs of a MuJoCo plant, recorded as arrays (no ROS).

``ramp`` is the move the tests and figures use (a constant-velocity move, as the package's
own trajectory). ``run_commands`` holds one command row per control period; ``run_followed``
closes each joint's loop with a ``TrajectoryFollower``. Both record the joints and the
payload at every t_k, before the command for [t_k, t_k+1) acts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shaped_control.core.discrete import StreamingShaper, discretize
from shaped_control.core.shapers import Shaper
from shaped_control.physics.follower import TrajectoryFollower
from shaped_control.physics.mujoco_plant import MujocoPlant


@dataclass(frozen=True)
class Recorded:
    """One run: t_k (s), joint positions and efforts (n, joints), payload position (n, 3)."""

    t_s: np.ndarray
    position: np.ndarray
    effort: np.ndarray
    payload: np.ndarray


def ramp(t_s: np.ndarray, start_s: float, duration_s: float, distance: float) -> np.ndarray:
    """A move of ``distance`` at constant velocity from ``start_s`` for ``duration_s``."""
    return distance * np.clip((np.asarray(t_s, float) - start_s) / duration_s, 0.0, 1.0)


def shaped(shaper: Shaper | None, signal: np.ndarray, dt_s: float) -> np.ndarray:
    """``signal`` (n,) or (n, joints) through one streaming shaper per column (None: as is)."""
    values = np.asarray(signal, dtype=float)
    if shaper is None:
        return values.copy()
    columns = values.reshape(len(values), -1)
    out = np.empty_like(columns)
    for j in range(columns.shape[1]):
        stream = StreamingShaper(discretize(shaper, dt_s), 1)
        out[:, j] = [stream.step((value,))[0] for value in columns[:, j]]
    return out.reshape(values.shape)


def _record(plant: MujocoPlant, k: int, into: tuple[np.ndarray, ...]) -> np.ndarray:
    """Store the joints and the payload at step ``k``; return the joint velocities."""
    sample = plant.joints()
    position, effort, payload = into
    position[k], effort[k] = sample.position, sample.effort
    if plant.has_payload:
        payload[k] = plant.payload().position
    return sample.velocity


def _arrays(plant: MujocoPlant, steps: int) -> tuple[np.ndarray, ...]:
    joints = len(plant.joint_names)
    return np.zeros((steps, joints)), np.zeros((steps, joints)), np.zeros((steps, 3))


def run_commands(plant: MujocoPlant, commands: np.ndarray, dt_s: float) -> Recorded:
    """Hold each row of ``commands`` (steps, actuators) for one control period ``dt_s``."""
    rows = np.asarray(commands, dtype=float).reshape(len(commands), -1)
    into = _arrays(plant, len(rows))
    for k, row in enumerate(rows):
        _record(plant, k, into)
        plant.step(row)
    return Recorded(np.arange(len(rows)) * dt_s, *into)


def run_followed(
    plant: MujocoPlant, follower: TrajectoryFollower, steps: int, joints: int
) -> Recorded:
    """Track ``follower``'s trajectory with the first ``joints`` joints for ``steps`` periods."""
    into = _arrays(plant, steps)
    dt_s = follower.dt_s
    for k in range(steps):
        velocity = _record(plant, k, into)
        position = into[0][k, :joints]
        plant.step(follower.effort(k * dt_s, position, velocity[:joints]))
    return Recorded(np.arange(steps) * dt_s, *into)
