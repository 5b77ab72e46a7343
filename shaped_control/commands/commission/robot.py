"""`shaped-control commission --robot`: commission one joint of a robot the package does not own.

The options name the joint, its command interface and the limits it must never leave;
``run`` checks them all before anything starts, then runs commands/commission/robot_compute
over a ROS client (nodes/excitation_client) and writes report.md, summary.json and the
commissioned params file into a new run folder.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from shaped_control.bag.joint_states import JOINT_STATES
from shaped_control.bag.replay_options import require_topic_name
from shaped_control.commands._shared.output import json_text
from shaped_control.commands._shared.run_folder import check_out, new_run_folder
from shaped_control.commands.commission.robot_compute import (
    PARAMS_FILE,
    RobotCommissioning,
    RobotRequest,
    commission_robot,
)
from shaped_control.commands.commission.robot_report import robot_markdown, robot_table
from shaped_control.core.errors import ConfigError, ShapedControlError, require_positive
from shaped_control.core.excitation import JointCommand, JointLimits
from shaped_control.core.identify import MIN_SEGMENT_S
from shaped_control.core.joint_shapers import NODE_ROWS, require_joints

#: The interfaces and the controller each usually has.
CONTROLLERS = {
    "commands": "forward_position_controller",
    "joint_trajectory": "joint_trajectory_controller",
}
#: Shapers with positive impulses only (a shaped move keeps the limits): the choices.
POSITIVE_SHAPERS = ("zv", "zvd", "zvdd", "ei")
#: Options only --robot takes (checked as given without it).
ROBOT_ONLY = ("joint", "span", "max_velocity", "max_acceleration", "joints", "interface")

GROUP_HELP = """\
Commission one joint of any ROS 2 robot instead of this package's own graph: a bounded
excitation is sent on the robot's command interface (never outside --span, --max-velocity
and --max-acceleration, which are required), /joint_states is recorded, the joint's mode is
identified from its effort and position (as identify --joint), a command_shaper params
file is written, and the same move is run unshaped and shaped to verify it. Time is the
robot's: each JointState message is answered with the plan at its stamp (a lockstep
simulator then steps once per answer). Example, a crane's trolley under a
forward_command_controller with joints trolley,hoist:
  shaped-control commission --robot --joint trolley --joints trolley,hoist
    --controller mujoco_plant --span -1 1.5 --max-velocity 0.5 --max-acceleration 1"""


def add_robot_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``--robot`` options of ``commission``."""
    robot = parser.add_argument_group("a robot the package does not own (--robot)", GROUP_HELP)
    add = robot.add_argument
    add("--robot", action="store_true", help="commission a joint of a running robot")
    add("--joint", metavar="NAME", help="the joint to commission (required)")
    add(
        "--span",
        nargs=2,
        type=float,
        metavar=("LOW", "HIGH"),
        help="the joint's position span it must stay in (required)",
    )
    add("--max-velocity", type=float, metavar="V", help="the joint's velocity limit (required)")
    add(
        "--max-acceleration",
        type=float,
        metavar="A",
        help="the joint's acceleration limit (required)",
    )
    add(
        "--interface",
        choices=tuple(CONTROLLERS),
        help="Float64MultiArray to /<controller>/commands (default) or one JointTrajectory per "
        "move to /<controller>/joint_trajectory",
    )
    add("--controller", metavar="NAME", help="the controller fed (default: the interface's usual)")
    add(
        "--joints",
        metavar="LIST",
        help="the controller's joints in command order (default: the joint alone); the others "
        "are held where they are",
    )
    add(
        "--state-topic",
        default=JOINT_STATES,
        metavar="TOPIC",
        help=f"the JointState topic (default {JOINT_STATES})",
    )
    _add_plan_arguments(robot)


#: The plan's options: flag, default (None: derived), metavar and help.
PLAN_OPTIONS = (
    ("--sample-period", 0.01, "S",
     "period of the commanded samples [s] (default 0.01: the controller's)"),
    ("--excitation-distance", None, "X", "the excitation's move (default a tenth of the span)"),
    ("--move-distance", None, "X", "the verification's move (default 0.4 of the span)"),
    ("--quiet-s", 20.0, "S", "quiet wait after the excitation, identified [s] (default 20)"),
    ("--window-s", 10.0, "S", "the shared residual window of the verification [s] (default 10)"),
    ("--settle-s", None, "S", "wait before the verification [s] (default: the excitation's "
     "vibration decayed to 2%% by the damping identified, at most 600)"),
    ("--umax", None, "N",
     "the actuator's effort limit (default unknown: no sample taken as saturated)"),
    ("--timeout-s", 30.0, "S",
     "wall time to wait for the robot's messages, beyond a plan's own length (default 30)"),
)  # fmt: skip


def _add_plan_arguments(robot: argparse._ArgumentGroup) -> None:
    """The sizes of the excitation and the verification, and the patience with the robot."""
    for flag, default, metavar, help in PLAN_OPTIONS:
        robot.add_argument(flag, type=float, default=default, metavar=metavar, help=help)
    robot.add_argument(
        "--shapers", default="zvd,zv", metavar="LIST",
        help="shapers verified, the first written (default zvd,zv; of "
        + ", ".join(POSITIVE_SHAPERS) + ")",
    )  # fmt: skip


def check_robot_only(args: argparse.Namespace) -> None:
    """Refuse a ``--robot`` option given without ``--robot``."""
    for name in ROBOT_ONLY:
        if getattr(args, name) is not None:
            raise ConfigError(f"--{name.replace('_', '-')} goes with --robot")


def _required(args: argparse.Namespace) -> None:
    """One line naming the first limit or joint missing: nothing is sent without them."""
    for name, why in (
        ("joint", "the joint to commission"),
        ("span", "the joint's position span LOW HIGH"),
        ("max_velocity", "the joint's velocity limit"),
        ("max_acceleration", "the joint's acceleration limit"),
    ):
        if getattr(args, name) is None:
            option = "--" + name.replace("_", "-")
            raise ConfigError(f"--robot needs {option} ({why}): nothing is sent without it")


#: The longest wait, window or time-out an option may ask for (s): an hour.
LONGEST_S = 3600.0


def _distance(
    name: str, value: float | None, default: float | None, high: float = math.inf
) -> float | None:
    """``value`` (``default`` if not given), finite, > 0 and at most ``high``; else ConfigError."""
    if value is None:
        return default
    if not math.isfinite(value):
        raise ConfigError(f"{name} {value!r} is not finite")
    require_positive(name, value)
    if value > high:
        raise ConfigError(f"{name}={value!r} is out of range: expected {name} <= {high:g}")
    return value


def _sample_period(value: float) -> float:
    """The plan's sample period, checked by the command shaper's own row (its output period)."""
    (row,) = (row for row in NODE_ROWS if row.name == "sample_period_s")
    return row.coerce(value, "--sample-period")


def robot_request(args: argparse.Namespace) -> RobotRequest:
    """The request of the options, every one checked (ConfigError naming the option)."""
    if args.offline or args.param:
        raise ConfigError(f"{'--offline' if args.offline else '-p'} does not go with --robot")
    _required(args)
    limits = JointLimits.checked(args.span, args.max_velocity, args.max_acceleration)
    joints = require_joints(
        [args.joint] if args.joints is None else [j.strip() for j in args.joints.split(",")]
    )
    if args.joint not in joints:
        raise ConfigError(f"--joints {args.joints!r} does not hold --joint {args.joint!r}")
    shapers = tuple(name.strip() for name in args.shapers.split(",") if name.strip())
    bad = [name for name in shapers if name not in POSITIVE_SHAPERS]
    if bad or not shapers or len(set(shapers)) != len(shapers):
        raise ConfigError(
            f"--shapers {args.shapers!r}: expected distinct names of "
            + ", ".join(POSITIVE_SHAPERS)
            + " (positive impulses only)"
        )
    _sample_period(args.sample_period)
    command_topic = f"/{args.controller or CONTROLLERS[args.interface or 'commands']}/commands"
    for option, topic in (("--state-topic", args.state_topic), ("--controller", command_topic)):
        require_topic_name(topic if topic.startswith("/") else f"/{topic}", option)
    for name in ("quiet_s", "window_s", "timeout_s"):
        _distance(f"--{name.replace('_', '-')}", getattr(args, name), 1.0, LONGEST_S)
    settle = _distance("--settle-s", args.settle_s, None, LONGEST_S)
    width = limits.high - limits.low
    interface = args.interface or "commands"
    return RobotRequest(
        command=JointCommand(
            args.joint,
            joints,
            interface,
            args.controller or CONTROLLERS[interface],
            args.state_topic,
            args.sample_period,
        ),
        limits=limits,
        excitation_m=_distance(
            "--excitation-distance", args.excitation_distance, 0.1 * width, width
        ),
        move_m=_distance("--move-distance", args.move_distance, 0.4 * width, width),
        quiet_s=args.quiet_s,
        window_s=args.window_s,
        settle_s=settle,
        shapers=shapers,
        tolerance=args.tolerance,
        umax_n=math.inf if args.umax is None else _distance("--umax", args.umax, 0.0),
        max_wn=require_positive("--max-wn", args.max_wn),
        min_segment_s=MIN_SEGMENT_S,
    )


def _commissioned(request: RobotRequest, session: Any, folder: Path) -> RobotCommissioning:
    """``commission_robot``; what stops it is said in ``folder``/INCOMPLETE.txt, then raised."""
    try:
        return commission_robot(request, session, folder)
    except (ShapedControlError, KeyboardInterrupt) as error:
        why = "interrupted" if isinstance(error, KeyboardInterrupt) else str(error)
        (folder / "INCOMPLETE.txt").write_text(f"The commissioning stopped: {why}\n")
        print(f"{folder} keeps what was done; see INCOMPLETE.txt", file=sys.stderr)
        raise


def run_robot(args: argparse.Namespace) -> int:
    """Commission the robot's joint of ``args`` into a new run folder; print the verification."""
    request = robot_request(args)
    check_out(Path(args.out))
    from shaped_control.nodes.excitation_client import (  # noqa: PLC0415 (rclpy: --robot only)
        RobotSession,
    )

    session = RobotSession(request.command, args.timeout_s)
    try:
        folder = new_run_folder(Path(args.out), "commission-robot")
        done = _commissioned(request, session, folder)
    finally:
        session.close()
    (folder / "summary.json").write_text(json_text(done.summary) + "\n")
    (folder / "report.md").write_text(robot_markdown(done.summary, done.identification))
    if args.json:
        print(json_text(done.summary))
    else:
        print(robot_table(done.summary))
        print(f"\nwritten: {folder}/ (report.md, summary.json, {PARAMS_FILE}, bags)")
    return 0
