"""`shaped-control identify BAG...`: the lightly damped modes of recorded runs.

For each bag: read the controller's effort, the measured x1 and (if recorded) the
accelerometer on the tool; identify the modes (``core.identify``); print a table with
each mode's frequency, damping, their uncertainty, its kind (structural or loop) and
the signals that saw it; say plainly what could not be seen and why; write a figure
with the spectra of the quiet segments and the fit, the modes marked.
"""

from __future__ import annotations

import argparse
import math
import sys

from shaped_control.bag.joint_states import IMU_AXES, JOINT_STATES
from shaped_control.commands._shared.labels import bag_labels
from shaped_control.commands._shared.options import (
    add_json_option,
    add_max_wn_option,
    add_plots_options,
    check_table_options,
)
from shaped_control.commands._shared.output import file_name, json_text, plot_folder
from shaped_control.commands.identify.compute import JointSource, identify_bag, identify_joint
from shaped_control.commands.identify.figures import plot_identification
from shaped_control.commands.identify.report import identified_modes_table
from shaped_control.core.errors import ConfigError, require_finite, require_positive
from shaped_control.core.identify import MIN_SEGMENT_S, UNITS, Identification

DESCRIPTION = (
    "Estimate the lightly damped modes of each recorded run from its free responses "
    "(the quiet waits after moves): frequency, damping ratio and their uncertainty, "
    "from the controller's effort and the measured x1 (and the accelerometer on the "
    "tool, if recorded). Each mode is classified structural (the model of mass 1 "
    "cannot explain it: what a shaper must cancel) or loop (the feedback's own), "
    "with the signals that saw it; what no signal could show is said, with the "
    "noise floor. Record a run of the commissioning scenario to identify."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``identify``."""
    parser.add_argument("bags", nargs="+", metavar="BAG", help="MCAP file or rosbag2 folder")
    parser.add_argument(
        "--signals", default=None, metavar="LIST",
        help="comma-separated signals to fit: effort, x1, imu (default: every one recorded)",
    )  # fmt: skip
    add_max_wn_option(parser)
    parser.add_argument(
        "--min-segment-s", type=float, default=MIN_SEGMENT_S, metavar="S",
        help=f"shortest quiet segment used [s] (default {MIN_SEGMENT_S:g})",
    )  # fmt: skip
    add_plots_options(parser, "folder for the PNGs (default: the first bag's folder)")
    add_json_option(parser, "print the result as JSON")
    robot = parser.add_argument_group(
        "any robot's joint states",
        "identify one joint of a sensor_msgs/JointState topic (as joint_state_broadcaster "
        "publishes it) instead of this package's run topics; x1 is then the joint's position",
    )
    robot.add_argument("--joint", metavar="NAME", help="the joint to identify")
    robot.add_argument(
        "--topic", default=JOINT_STATES, metavar="TOPIC",
        help=f"the JointState topic (default {JOINT_STATES})",
    )  # fmt: skip
    robot.add_argument(
        "--excitation-end", type=float, metavar="S",
        help="with --joint, required: the stamp [s] when the excitation ended (the bag holds "
        "no reference; the free response after it is fitted)",
    )  # fmt: skip
    robot.add_argument(
        "--umax", type=float, metavar="N",
        help="with --joint: the actuator's effort limit (default: unknown, no sample is taken "
        "as saturated)",
    )  # fmt: skip
    robot.add_argument(
        "--imu-topic", metavar="TOPIC",
        help="with --joint: a sensor_msgs/Imu on the tip or payload, if recorded: its "
        "acceleration is fitted too (signal imu), taken at the joint's stamps",
    )  # fmt: skip
    robot.add_argument(
        "--imu-axis", choices=IMU_AXES, default="x",
        help="with --imu-topic: the axis of its linear acceleration (default x)",
    )  # fmt: skip


def joint_source(args: argparse.Namespace, use: list[str] | None) -> JointSource | None:
    """The joint of ``--joint`` with what the bag cannot say, checked; None without it."""
    if args.joint is None:
        given = (
            (args.excitation_end, "--excitation-end"),
            (args.topic, "--topic"),
            (args.imu_topic, "--imu-topic"),
        )
        for value, name in given:
            if value not in (None, JOINT_STATES):
                raise ConfigError(f"{name} goes with --joint NAME (a JointState topic)")
        return None
    if args.excitation_end is None:
        raise ConfigError(
            "--joint needs --excitation-end S: a JointState bag holds no reference, so say "
            "when the excitation ended (the free response after it is fitted)"
        )
    if use is not None and "imu" in use and args.imu_topic is None:
        raise ConfigError(
            "--signals imu: a JointState topic carries effort and position only (give "
            "--imu-topic TOPIC, a sensor_msgs/Imu)"
        )
    end_s = require_finite("--excitation-end", args.excitation_end)
    umax_n = math.inf if args.umax is None else require_positive("--umax", args.umax)
    return JointSource(args.joint, end_s, args.topic, umax_n, args.imu_topic, args.imu_axis)


def parse_signals(text: str | None) -> list[str] | None:
    """``effort,x1`` as a list (None: every signal recorded); unknown names refused."""
    if text is None:
        return None
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in UNITS]
    if unknown or not names:
        raise ConfigError(
            f"--signals {text!r}: {', '.join(unknown) or 'no signal'} is not a signal: "
            "expected a comma-separated list of " + ", ".join(UNITS)
        )
    return names


#: The options that name a parameter of the table, checked by its row.
TABLE_OPTIONS = {"--max-wn": ("shaper", "wn_rad_s"), "--umax": ("plant", "umax_n")}


def run(args: argparse.Namespace) -> int:
    """Identify the modes of each bag of ``args``; print them, write the figures."""
    check_table_options(args, TABLE_OPTIONS)
    use = parse_signals(args.signals)
    require_positive("--min-segment-s", args.min_segment_s)
    source = joint_source(args, use)
    if source is not None:
        print(
            f"note: joint {source.joint}'s own model is unknown: every mode found is counted "
            "structural",
            file=sys.stderr,
        )
    folder = None if args.no_plots else plot_folder(args.plots, args.bags)
    labels = bag_labels(args.bags)
    results: dict[str, Identification] = {}
    for index, (bag, label) in enumerate(zip(args.bags, labels, strict=True), start=1):
        print(f"[{index}/{len(args.bags)}] {label}: identifying ...", file=sys.stderr, flush=True)
        results[label] = (
            identify_bag(bag, use, args.max_wn, args.min_segment_s)
            if source is None
            else identify_joint(bag, source, use, args.max_wn, args.min_segment_s)
        )
    written = []
    if folder is not None:
        for label, result in results.items():
            path = folder / f"{file_name(label)}_identify.png"
            written.append(plot_identification(result, f"{label}: identified modes", path))
    if args.json:
        keyed = dict(zip(args.bags, results.values(), strict=True))
        print(json_text({bag: result.to_dict() for bag, result in keyed.items()}))
        return 0
    print(identified_modes_table(results))
    for label, result in results.items():
        print(f"\n{label}:")
        for line in result.statements():
            print(f"  {line}")
    for path in written:
        print(f"plot: {path}")
    return 0
