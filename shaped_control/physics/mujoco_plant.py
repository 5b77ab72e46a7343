"""A MuJoCo model as a plant: load an MJCF file, check it, step it, read its joints and payload.

The model IS the plant: nothing here writes dynamics. ``MujocoPlant`` holds the named joints
(hinge or slide, read as joint_state_broadcaster reports them: position, velocity and the
actuators' generalised force as effort), the named actuators (each a position servo or a
motor, as the command interface says) and optionally a payload body whose world pose and
velocity are the truth no sensor sees. One control period is a whole number of physics
timesteps; each ``step`` holds the command for the period (zero-order hold) and checks that
the state stayed finite and that MuJoCo did not flag the step as unstable (MuJoCo resets
its data after a bad acceleration, so a finite state alone does not prove a good step).
No ROS import.
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from shaped_control.core.errors import ConfigError, ShapedControlError, clip, shown

#: Where the shipped models are in a source checkout (installed: share/shaped_control/models).
_SOURCE_MODELS = Path(__file__).resolve().parents[2] / "models"
_SHARE = "shaped_control"
#: A control period must be this close (ns) to a whole number of physics timesteps.
_DIVIDE_TOLERANCE_NS = 1e-3
#: MuJoCo's warnings that mean the step went unstable (it resets the data after them).
_UNSTABLE = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)
#: The joint types a plant reads (one coordinate each).
_JOINT_KINDS = frozenset({int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)})


_LOG = logging.getLogger("mujoco")


def _log_warning(text: str) -> None:
    """MuJoCo's warnings to the ``mujoco`` logger (not to stdout and MUJOCO_LOG.TXT)."""
    _LOG.warning(text)


class ModelError(ConfigError):
    """The MJCF file does not load, or lacks what the plant was told to use."""


class UnstableError(ShapedControlError):
    """A physics step went unstable (NaN or a huge value in the state): the plant stops."""


class CommandInterface(enum.Enum):
    """What a command means: a position setpoint of a servo, or a force of a motor."""

    POSITION = "position"
    EFFORT = "effort"


def models_dir() -> Path:
    """The shipped models: the checkout's models/ or the installed share/ copy."""
    if _SOURCE_MODELS.is_dir():
        return _SOURCE_MODELS
    from ament_index_python.packages import (  # noqa: PLC0415 (an installed package only)
        get_package_share_directory,
    )

    return Path(get_package_share_directory(_SHARE)) / "models"


def shipped_model(name: str) -> Path:
    """The path of a model shipped with the package (``crane``, ``arm``), or ``name`` itself.

    A name without a suffix or a slash is a shipped model; anything else is a path.
    """
    if Path(name).suffix or "/" in name:
        return Path(name)
    return models_dir() / f"{name}.xml"


def load_model(path: str | Path) -> mujoco.MjModel:
    """Compile the MJCF file at ``path``; raise ModelError with MuJoCo's reason on one line."""
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as error:
        raise ModelError(f"model={clip(str(path))} does not load: {clip(error, 300)}") from None


def substeps_of(control_period_s: float, timestep_s: float) -> int:
    """Physics timesteps per control period; ConfigError unless the timestep divides it."""
    for name, value in (("control_period_s", control_period_s), ("timestep_s", timestep_s)):
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigError(f"{name}={value!r} is invalid: expected a positive time (s)")
    ratio = control_period_s / timestep_s
    count = round(ratio)
    if count < 1 or abs(ratio - count) * timestep_s * 1e9 > _DIVIDE_TOLERANCE_NS:
        raise ConfigError(
            f"timestep_s={timestep_s!r} does not divide control_period_s={control_period_s!r} "
            f"({ratio:.6g} steps): expected a whole number of physics steps per period"
        )
    return count


def _ids(model: mujoco.MjModel, kind: mujoco.mjtObj, names: Sequence[str], what: str) -> list[int]:
    """The ids of ``names`` in ``model``; ModelError naming every one that is missing."""
    ids = [mujoco.mj_name2id(model, kind, name) for name in names]
    missing = [name for name, index in zip(names, ids, strict=True) if index < 0]
    if missing:
        raise ModelError(
            f"the model has no {what} named {', '.join(map(repr, missing))}: it has "
            + (", ".join(_names(model, kind)) or "none")
        )
    return ids


def _names(model: mujoco.MjModel, kind: mujoco.mjtObj) -> list[str]:
    count = {mujoco.mjtObj.mjOBJ_JOINT: model.njnt, mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu}
    count[mujoco.mjtObj.mjOBJ_BODY] = model.nbody
    names = (mujoco.mj_id2name(model, kind, i) for i in range(count[kind]))
    return [repr(name) for name in names if name]


def _check_actuator(model: mujoco.MjModel, index: int, interface: CommandInterface) -> None:
    """ModelError unless actuator ``index`` is a servo (position) or a motor (effort)."""
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, index)
    gain, bias = model.actuator_gainprm[index], model.actuator_biasprm[index]
    affine = int(model.actuator_biastype[index]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
    servo = affine and bias[1] == -gain[0] and gain[0] > 0.0
    motor = int(model.actuator_biastype[index]) == int(mujoco.mjtBias.mjBIAS_NONE)
    wanted = servo if interface is CommandInterface.POSITION else motor
    if not wanted:
        kind = "a position servo" if interface is CommandInterface.POSITION else "a motor"
        raise ModelError(
            f"actuator {name!r} is not {kind}, as command_interface={interface.value!r} "
            "expects (a <position> or a <motor> element)"
        )


def _driven_joint(model: mujoco.MjModel, index: int) -> int:
    """The joint actuator ``index`` drives; ModelError unless it drives a joint."""
    if int(model.actuator_trntype[index]) != int(mujoco.mjtTrn.mjTRN_JOINT):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, index)
        raise ModelError(f"actuator {name!r} does not drive a joint (a tendon or a site)")
    return int(model.actuator_trnid[index, 0])


@dataclass(frozen=True)
class JointSample:
    """The named joints at one instant, as joint_state_broadcaster reports them (SI units)."""

    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass(frozen=True)
class PayloadSample:
    """The payload body in the world frame: position (m), quaternion (w, x, y, z), velocities."""

    position: np.ndarray  # (3,) m
    orientation: np.ndarray  # (4,) w, x, y, z
    linear: np.ndarray  # (3,) m/s
    angular: np.ndarray  # (3,) rad/s


class MujocoPlant:
    """One MuJoCo model stepped at the control period with the command held (see module doc).

    ``joints`` are read, ``actuators`` commanded (one value each, in that order; each
    drives one joint, named in ``actuated_joints``);
    ``timestep_s`` replaces the model's own timestep (None: keep it). The state starts at
    the model's first keyframe if it has one (its ``ctrl`` too), else at the model's rest.
    Raises ModelError for a model that does not load or lacks a name, ConfigError for a
    timestep that does not divide the control period.
    """

    def __init__(
        self,
        model_path: str | Path,
        joints: Sequence[str],
        actuators: Sequence[str],
        control_period_s: float,
        *,
        timestep_s: float | None = None,
        interface: CommandInterface = CommandInterface.POSITION,
        payload: str = "",
    ) -> None:
        mujoco.set_mju_user_warning(_log_warning)  # UnstableError carries the reason
        self.model = load_model(model_path)
        if timestep_s is not None:
            self.model.opt.timestep = timestep_s
        self.substeps = substeps_of(control_period_s, float(self.model.opt.timestep))
        self.data = mujoco.MjData(self.model)
        self._warnings = self.data.warning.number  # a live view of MuJoCo's warning counts
        self.joint_names = tuple(joints)
        self.actuator_names = tuple(actuators)
        joint_ids = _ids(self.model, mujoco.mjtObj.mjOBJ_JOINT, self.joint_names, "joint")
        for name, index in zip(self.joint_names, joint_ids, strict=True):
            if int(self.model.jnt_type[index]) not in _JOINT_KINDS:
                raise ModelError(f"joint {name!r} is not a hinge or a slide joint")
        self._qpos = np.array([self.model.jnt_qposadr[i] for i in joint_ids], dtype=np.intp)
        self._dof = np.array([self.model.jnt_dofadr[i] for i in joint_ids], dtype=np.intp)
        self._ctrl = np.array(
            _ids(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, self.actuator_names, "actuator"),
            dtype=np.intp,
        )
        for index in self._ctrl:
            _check_actuator(self.model, int(index), interface)
        driven = [_driven_joint(self.model, int(index)) for index in self._ctrl]
        self.actuated_joints = tuple(
            mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_JOINT, i) for i in driven
        )
        self._driven_qpos = np.array([self.model.jnt_qposadr[i] for i in driven], dtype=np.intp)
        self._driven_dof = np.array([self.model.jnt_dofadr[i] for i in driven], dtype=np.intp)
        self._payload = -1
        if payload:
            (self._payload,) = _ids(self.model, mujoco.mjtObj.mjOBJ_BODY, [payload], "body")
        self.reset()

    @property
    def time_s(self) -> float:
        """Physics time (s)."""
        return float(self.data.time)

    @property
    def has_payload(self) -> bool:
        """Whether a payload body was named."""
        return self._payload >= 0

    def reset(self) -> None:
        """Back to the start: the first keyframe (state and ctrl), else the model's rest."""
        if self.model.nkey:
            mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        else:
            mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

    def initial_command(self) -> np.ndarray:
        """The command the model starts with (its keyframe's ctrl for the named actuators)."""
        return self.data.ctrl[self._ctrl].copy()

    def step(self, command: Sequence[float] | np.ndarray) -> None:
        """Hold ``command`` (one value per actuator) for one control period.

        Raises ConfigError for a command of the wrong length or not finite (nothing is
        stepped), UnstableError if the physics went unstable (the plant must stop).
        """
        values = np.asarray(command, dtype=float)
        if values.shape != self._ctrl.shape:
            raise ConfigError(
                f"command={shown(values.tolist())} has {values.size} values: expected "
                f"{self._ctrl.size} ({', '.join(self.actuator_names)})"
            )
        if not np.isfinite(values).all():
            raise ConfigError(f"command={shown(values.tolist())} is not finite")
        self.data.ctrl[self._ctrl] = values
        started_s = self.data.time
        flagged = self._flagged()
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, self.data)
        # MuJoCo resets its data after a bad qpos, qvel or qacc, and counts the warning; the
        # last integration is checked here (MuJoCo would check it in the next step)
        state = self.data.qpos.sum() + self.data.qvel.sum()
        if self._flagged() > flagged or not math.isfinite(state):
            self._fail(started_s)

    def _flagged(self) -> int:
        """How many unstable steps MuJoCo has counted so far."""
        counts = self._warnings
        return int(counts[_UNSTABLE[0]] + counts[_UNSTABLE[1]] + counts[_UNSTABLE[2]])

    def _fail(self, started_s: float) -> None:
        """Raise UnstableError with MuJoCo's reason for the step that started at ``started_s``."""
        reasons = [
            mujoco.mju_warningText(warning, self.data.warning[warning].lastinfo)
            for warning in _UNSTABLE
            if self.data.warning[warning].number
        ]
        reason = "; ".join(reasons) or "the state is not finite"
        raise UnstableError(
            f"the physics went unstable in the step from t={started_s:.6f} s: {reason}"
        )

    def joints(self) -> JointSample:
        """Position, velocity and actuator effort of the named joints, now."""
        return JointSample(
            self.data.qpos[self._qpos].copy(),
            self.data.qvel[self._dof].copy(),
            self.data.qfrc_actuator[self._dof].copy(),
        )

    def actuated(self) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity of the joint each actuator drives (``actuated_joints``), now."""
        return self.data.qpos[self._driven_qpos].copy(), self.data.qvel[self._driven_dof].copy()

    def payload(self) -> PayloadSample:
        """World pose and velocity of the payload body (ConfigError if none was named)."""
        if self._payload < 0:
            raise ConfigError("payload is not set: name a payload body to read its truth")
        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self._payload, velocity, 0
        )
        return PayloadSample(
            self.data.xpos[self._payload].copy(),
            self.data.xquat[self._payload].copy(),
            velocity[3:].copy(),
            velocity[:3].copy(),
        )
