"""`shaped-control commission`: excite, identify, recommend, verify, compare.

1. Excite: run the commissioning scenario (short moves, quiet waits, unshaped) over the
   node graph in lockstep, recorded (or offline with ``--offline``).
2. Identify the modes from that run (``core.identify``): the structural one, and the
   loop's own lightly damped pairs.
3. Recommend a shaper for the structural mode's band (frequency and damping with their
   uncertainty, widened to at least ``--wn-fraction``) with ``core.recommend``. With loop
   modes identified, convolve it with a design for each of them (``extra_modes_*``: the
   shaper node shapes every extra mode with the primary's type, so of the types that meet
   the structural band the one whose whole multi-mode shaper is shortest is taken).
4. Verify: run the paper's move (the trajectory's defaults) with the same plant and
   controller and the commissioned shaper.
5. Compare it with the unshaped run, with the same design for the nominal mode (the
   shaper table's defaults, the paper's 10 rad/s and 5 %) and, when it is multi-mode,
   with the structural design alone, all in one residual window (``compare_metrics``).

The run folder holds the excitation's bag, the identification (JSON and figure), the
commissioned params file (``commissioned_shaper.yaml``: a ``shaper:`` section for
``--params-file``), the verification runs, ``report.md``, ``summary.json`` and
``comparison.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shaped_control.commands._shared.options import (
    add_json_option,
    add_max_wn_option,
    add_out_option,
    add_param_option,
    add_params_file_option,
    check_table_options,
)
from shaped_control.commands._shared.output import json_text
from shaped_control.commands._shared.run_folder import (
    check_graph_files,
    check_out,
    new_run_folder,
)
from shaped_control.commands.commission.compute import (
    DEFAULT_SCENARIO,
    DEFAULT_WN_FRACTION,
    Request,
    Runner,
    commission,
)
from shaped_control.commands.commission.report import report_markdown, verification_table
from shaped_control.commands.commission.robot import (
    add_robot_arguments,
    check_robot_only,
    run_robot,
)
from shaped_control.commands.identify.report import identified_modes_table
from shaped_control.config import scenario_path
from shaped_control.core.errors import ShapedControlError, require_range

DESCRIPTION = (
    "The commissioning chain: 1. run the commissioning scenario (short moves and "
    "quiet waits) over the ROS 2 graph, recorded; 2. identify its modes; 3. recommend "
    "a shaper for the structural mode's band, convolved with one for each identified "
    "loop mode (the PID's own pair; multi-mode); 4. run the paper's move with it on the "
    "same machine; 5. compare with the unshaped run, the shaper designed for the "
    "nominal values and, if multi-mode, the structural design alone, in one window, "
    "each shaper's delay beside what it removes. Writes report.md, "
    "commissioned_shaper.yaml (a params file), "
    "figures and summary.json into a new run folder. With --robot: the same chain for a "
    "joint of any ROS 2 robot, over its own command interface (see below)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``commission``."""
    add_params_file_option(
        parser,
        f"the excitation: a scenario name or params file (default {DEFAULT_SCENARIO}; "
        "commissioning_smc for SMC)",
        default=DEFAULT_SCENARIO,
    )
    add_param_option(
        parser, "override a parameter of every run, e.g. -p plant.k2_n_m=5 (a mistuned machine)"
    )
    parser.add_argument(
        "--tolerance", type=float, default=0.05,
        help="vibration the recommended shaper may leave anywhere in the band (default 0.05)",
    )  # fmt: skip
    parser.add_argument(
        "--wn-fraction", type=float, default=DEFAULT_WN_FRACTION, metavar="F",
        help=f"least half-width of the band, a fraction of wn (default {DEFAULT_WN_FRACTION:g})",
    )  # fmt: skip
    add_max_wn_option(parser)
    parser.add_argument(
        "--offline", action="store_true", help="use the offline simulator instead of the graph"
    )
    add_out_option(parser, "parent of the run folder (default runs)")
    add_json_option(parser, "print the summary as JSON")
    add_robot_arguments(parser)


#: The options that name a parameter of the table, checked by its row.
TABLE_OPTIONS = {"--max-wn": ("shaper", "wn_rad_s"), "--umax": ("controller", "umax_n")}


def run(args: argparse.Namespace) -> int:
    """Commission the machine of ``args`` into a new run folder; print the verification."""
    check_table_options(args, TABLE_OPTIONS)
    if args.robot:
        return run_robot(args)
    check_robot_only(args)
    require_range("--tolerance", args.tolerance, 0.0, 1.0, low_open=True, high_open=True)
    require_range("--wn-fraction", args.wn_fraction, 0.0, 0.5, high_open=True)
    runner = Runner([scenario_path(args.params_file)], args.param, args.offline)
    runner.config()  # refuse a bad scenario or -p before anything runs
    check_out(Path(args.out))
    if not args.offline:
        check_graph_files(runner.files)
    runner.folder = folder = new_run_folder(Path(args.out), "commission")
    try:
        request = Request(args.params_file, args.max_wn, args.wn_fraction, args.tolerance)
        done = commission(request, runner, folder)
    except (ShapedControlError, KeyboardInterrupt) as error:
        why = "interrupted" if isinstance(error, KeyboardInterrupt) else str(error)
        (folder / "INCOMPLETE.txt").write_text(f"The commissioning stopped: {why}\n")
        print(f"{folder} keeps what was done; see INCOMPLETE.txt", file=sys.stderr)
        raise
    (folder / "summary.json").write_text(json_text(done.summary) + "\n")
    (folder / "report.md").write_text(
        report_markdown(args, done.result, done.summary, done.recommended_type, done.multimode)
    )
    if args.json:
        print(json_text(done.summary))
    else:
        print(identified_modes_table({"excitation": done.result}))
        print()
        print(verification_table(done.summary["verification"]))
        print(f"\nwritten: {folder}/ (report.md, commissioned_shaper.yaml, figures)")
    return 0
