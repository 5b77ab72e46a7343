"""The work of `commission --robot`: excite a robot's joint, identify, write the shaper, verify.

1. Excite: from where the joint is, one bounded move and a quiet wait (core/excitation),
   sent on the robot's command interface and recorded (nodes/excitation_client).
2. Identify the joint's modes from its effort and position after the move, as ``identify
   --joint`` does (commands/identify/compute), and take the one that lasts (``lasting_mode``:
   not a servo loop's well-damped transient, however large); where the bag holds a payload
   truth, its own swing frequency is measured beside it (never used for the identification).
3. Write ``commissioned_shaper.yaml``: a ``command_shaper:`` section for that joint,
   checked by the command shaper node's own parameter rows.
4. Verify: after a settling wait, the same move with each shaper (the command shaper's
   streaming convolution) and unshaped, residual vibration in one shared window
   (physics/verification), each shaper's delay beside its reduction.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from shaped_control.bag.joint_states import PAYLOAD_TRUTH, read_joint, read_payload
from shaped_control.bag.reader import open_bag
from shaped_control.commands._shared.output import progress
from shaped_control.commands.identify.compute import JointSource, identify_joint
from shaped_control.config import ROS_PARAMETERS, params_file_text
from shaped_control.core.discrete import DiscreteShaper
from shaped_control.core.errors import ConfigError
from shaped_control.core.excitation import (
    JointCommand,
    JointLimits,
    VerifyTiming,
    excitation_plan,
    target,
    verification_plan,
)
from shaped_control.core.formatting import estimate
from shaped_control.core.identify import Identification, IdentifiedMode
from shaped_control.core.joint_shapers import (
    COMMAND_SHAPER,
    NODE_ROWS,
    design_joint_shapers,
    joint_rows,
    require_joints,
)
from shaped_control.physics.swing import damped_frequency
from shaped_control.physics.verification import Window, comparison, residuals

#: The params file written into the run folder.
PARAMS_FILE = "commissioned_shaper.yaml"
#: The settling wait decays the excitation's vibration to this share (by the damping found).
SETTLE_SHARE = 0.02
#: Longest automatic settling wait (s).
MAX_SETTLE_S = 600.0
#: The payload truth's frequency is measured from this long after the excitation (s).
TRUTH_MARGIN_S = 0.5


@dataclass(frozen=True)
class RobotRequest:
    """What the user said: the joint and its interface, its limits, the plan's sizes."""

    command: JointCommand
    limits: JointLimits
    excitation_m: float
    move_m: float
    quiet_s: float
    window_s: float
    settle_s: float | None  # None: from the damping identified
    shapers: tuple[str, ...]  # the first is written
    tolerance: float
    umax_n: float
    max_wn: float
    min_segment_s: float


def shaper_section(request: RobotRequest, mode: IdentifiedMode, name: str) -> dict[str, Any]:
    """The command shaper's parameters: ``name`` for the joint, none for the others held."""
    own = {"type": name, "wn_rad_s": mode.wn_rad_s, "zeta": mode.zeta}
    if name == "ei":
        own["tolerance"] = request.tolerance
    values: dict[str, Any] = {
        "mode": "realtime",
        "input": request.command.interface,
        "interface": "position",
        "controller": request.command.controller,
        "joints": list(request.command.joints),
        "sample_period_s": request.command.dt_s,
        "state_topic": request.command.state_topic,
    }
    for joint in request.command.joints:
        values[joint] = own if joint == request.command.joint else {"type": "none"}
    return values


def checked_shapers(section: Mapping[str, Any]) -> tuple[DiscreteShaper, ...]:
    """The joints' shapers of a ``command_shaper`` section, by the node's own parameter rows.

    Every value is coerced by its row (ConfigError naming ``command_shaper.<name>``), the
    joints by the node's rule, and each joint's shaper designed as the node designs it.
    """
    joints = require_joints(section["joints"])
    rows = {spec.name: spec for spec in NODE_ROWS}
    rows.update({spec.name: spec for joint in joints for spec in joint_rows(joint)})
    values: dict[str, Any] = {name: spec.default for name, spec in rows.items()}
    flat = {key: value for key, value in section.items() if key not in (*joints, "joints")}
    flat.update({f"{j}.{k}": v for j in joints for k, v in section[j].items()})
    for name, value in flat.items():
        if name not in rows:
            raise ConfigError(f"{COMMAND_SHAPER}.{name} is not a parameter of the command shaper")
        values[name] = rows[name].coerce(value)
    return design_joint_shapers(values, joints, float(values["sample_period_s"]))


def settle_s(request: RobotRequest, mode: IdentifiedMode) -> float:
    """The wait before the verification: the given one, or the excitation's decay time."""
    if request.settle_s is not None:
        return request.settle_s
    rate = mode.zeta * mode.wn_rad_s
    return MAX_SETTLE_S if rate <= 0.0 else min(math.log(1 / SETTLE_SHARE) / rate, MAX_SETTLE_S)


def truth_frequency(bag: Path, quiet_from_s: float) -> float | None:
    """The damped frequency (rad/s) of the payload truth's horizontal swing (None: no truth)."""
    if PAYLOAD_TRUTH not in open_bag(bag).topics():
        return None
    t_s, payload = read_payload(bag)
    quiet = t_s >= quiet_from_s
    horizontal = payload[quiet, :2]
    axis = int(np.argmax(np.ptp(horizontal, axis=0)))
    return damped_frequency(t_s[quiet], horizontal[:, axis])


def lasting_mode(identification: Identification, signal: str = "effort") -> IdentifiedMode:
    """The structural mode in ``signal`` whose vibration lasts most: the swing to cancel.

    Each mode is weighed by its amplitude times its decay time 1 / (zeta wn), the area under
    its envelope: a joint under a stiff trajectory follower shows the follower's own
    well-damped mode largest just after a move (the MuJoCo arm: 10.9 rad/s, zeta 0.48, four
    times the payload swing's amplitude), though it is gone in half a second and no shaper
    is needed for it. An undamped mode outweighs every damped one. ConfigError if none.
    """
    modes = [mode for mode in identification.structural if signal in mode.detections]
    if not modes:
        raise ConfigError(f"no structural mode was identified in {signal}: nothing to shape")

    def weight(mode: IdentifiedMode) -> float:
        rate = mode.zeta * mode.wn_rad_s
        return math.inf if rate <= 0.0 else mode.detections[signal].amplitude / rate

    return max(modes, key=weight)


def mode_dict(mode: IdentifiedMode) -> dict[str, float]:
    """The identified mode with its damped frequency."""
    return {
        "wn_rad_s": mode.wn_rad_s,
        "zeta": mode.zeta,
        "wn_std_rad_s": mode.wn_std,
        "zeta_std": mode.zeta_std,
        "wd_rad_s": mode.wn_rad_s * math.sqrt(max(0.0, 1.0 - mode.zeta**2)),
    }


@dataclass
class RobotCommissioning:
    """Everything done: the identification, the mode, the summary for the report."""

    identification: Identification
    mode: IdentifiedMode
    summary: dict[str, Any]


def excite_and_identify(
    request: RobotRequest, session: Any, folder: Path
) -> tuple[Identification, IdentifiedMode, dict[str, Any], float]:
    """Steps 1 and 2; the identification, its mode, the summary's part and the position."""
    start = session.start_positions()[request.command.joint]
    plan = excitation_plan(
        start, request.limits, request.command.dt_s, request.excitation_m, request.quiet_s
    )
    progress(
        f"[1/4] excitation: {start:.4g} to {plan.end:.4g} then {request.quiet_s:g} s quiet "
        f"({plan.length} samples) on {request.command.command_topic}"
    )
    run = session.run(plan.positions(), folder / "excitation")
    end_s = run.start_s + plan.marks["end"] * request.command.dt_s
    progress(
        f"[2/4] identifying {request.command.joint} from its effort and position, "
        f"{end_s - run.start_s:.3f} s after the first sample on"
    )
    source = JointSource(request.command.joint, end_s, request.command.state_topic, request.umax_n)
    found = identify_joint(run.bag, source, None, request.max_wn, request.min_segment_s)
    mode = lasting_mode(found)
    identified = mode_dict(mode)
    truth = truth_frequency(run.bag, end_s + TRUTH_MARGIN_S)
    part = {
        "bag": str(run.bag),
        "from": start,
        "to": plan.end,
        "start_s": run.start_s,
        "end_s": end_s,
        "samples": plan.length,
        "identified": identified,
        "truth_wd_rad_s": truth,
        "wd_error": None if truth is None else identified["wd_rad_s"] / truth - 1.0,
    }
    return found, mode, part, plan.end


def write_params(request: RobotRequest, mode: IdentifiedMode, folder: Path) -> dict[str, Any]:
    """Step 3: the commissioned params file, checked; each shaper to verify (name: shaper)."""
    sections = {name: shaper_section(request, mode, name) for name in request.shapers}
    shapers = {}
    for name, section in sections.items():
        (shaper,) = (
            s
            for j, s in zip(request.command.joints, checked_shapers(section), strict=True)
            if j == request.command.joint
        )
        shapers[name] = shaper
    first = request.shapers[0]
    comment = (
        f"Commissioned by shaped-control commission --robot: joint {request.command.joint}, mode "
        f"{estimate(mode.wn_rad_s, mode.wn_std)} rad/s, zeta {estimate(mode.zeta, mode.zeta_std)} "
        "(from its effort and position)\n"
        f"Use: ros2 run shaped_control command_shaper --ros-args --params-file {PARAMS_FILE}"
    )
    text = params_file_text({COMMAND_SHAPER: {ROS_PARAMETERS: sections[first]}}, comment)
    (folder / PARAMS_FILE).write_text(text)
    return shapers


def verify(
    request: RobotRequest,
    session: Any,
    folder: Path,
    start: float,
    *,
    shapers: Mapping[str, DiscreteShaper],
    settle: float,
) -> dict[str, Any]:
    """Step 4: the same move with each shaper and unshaped, measured in one window."""
    timing = VerifyTiming(settle, request.window_s)
    plan = verification_plan(start, request.limits, request.move_m, shapers, timing)
    progress(
        f"[4/4] verification: {settle:.1f} s settling, then the move shaped by "
        f"{', '.join(shapers)} and unshaped ({plan.length} samples)"
    )
    run = session.run(plan.positions(), folder / "verification")
    names = (*shapers, "unshaped")
    starts = {name: run.start_s + plan.marks[name] * request.command.dt_s for name in names}
    window = Window(
        plan.marks["window_start"] * request.command.dt_s,
        plan.marks["window_length"] * request.command.dt_s,
    )
    t_s, signal, what = vibration(run.bag, request)
    measured = residuals(t_s, signal, starts, window)
    delays = {name: float(s.delays[-1]) * s.dt_s for name, s in shapers.items()}
    return {
        "bag": str(run.bag),
        "signal": what,
        "settle_s": settle,
        "move": {"from": start, "to": target(start, request.move_m, request.limits)},
        "window": {"offset_s": window.offset_s, "length_s": window.length_s},
        "starts_s": starts,
        "rows": comparison(measured, delays),
    }


def vibration(bag: Path, request: RobotRequest) -> tuple[np.ndarray, np.ndarray, str]:
    """Stamps, the vibration measured and its name: the payload truth, else the effort."""
    if PAYLOAD_TRUTH in open_bag(bag).topics():
        t_s, payload = read_payload(bag)
        return t_s, payload[:, :2], "payload horizontal position (truth) [m]"
    series = read_joint(bag, request.command.joint, request.command.state_topic)
    return (
        series.t_s,
        series.effort,
        f"effort of {request.command.joint} (no payload truth recorded)",
    )


def commission_robot(request: RobotRequest, session: Any, folder: Path) -> RobotCommissioning:
    """The four steps into ``folder``; ConfigError (one line) for what stops them."""
    found, mode, excitation, position = excite_and_identify(request, session, folder)
    progress(
        f"[3/4] writing {PARAMS_FILE}: {request.shapers[0]} for "
        f"{mode.wn_rad_s:.4f} rad/s, zeta {mode.zeta:.4f}"
    )
    shapers = write_params(request, mode, folder)
    verification = verify(
        request, session, folder, position, shapers=shapers, settle=settle_s(request, mode)
    )
    summary = {
        "robot": {
            "joint": request.command.joint,
            "joints": list(request.command.joints),
            "interface": request.command.interface,
            "command_topic": request.command.command_topic,
            "state_topic": request.command.state_topic,
            "sample_period_s": request.command.dt_s,
            "limits": {
                "span": [request.limits.low, request.limits.high],
                "max_velocity": request.limits.max_velocity,
                "max_acceleration": request.limits.max_acceleration,
            },
        },
        "excitation": excitation,
        "commissioned": {
            "params_file": str(folder / PARAMS_FILE),
            "type": request.shapers[0],
            **mode_dict(mode),
        },
        "verification": verification,
    }
    return RobotCommissioning(found, mode, summary)
