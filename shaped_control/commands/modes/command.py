"""`shaped-control modes`: the closed loop's modes, a multi-mode shaper for them, what it buys.

The modes come from ``core.modes`` (the exact discrete-time loop of the scenario's plant
and controller). Four shapers are then simulated side by side and measured in one shared
residual window (``core.metrics.compare_metrics``): none, the scenario's own mode with the
chosen type, the closed loop's structural mode alone, and the multi-mode design (the
structural mode convolved with the loop's own pole pairs). A run folder gets the report
(Markdown), the pole map and the responses of both masses (PNG) and the JSON; ``--write``
writes a params file of the multi-mode design that the graph, the nodes and
``--params-file`` take.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from shaped_control.commands._shared.options import (
    add_json_option,
    add_out_option,
    add_param_option,
    add_params_file_option,
    add_settle_option,
    shaper_names,
)
from shaped_control.commands._shared.output import json_text, progress
from shaped_control.commands._shared.run_folder import check_out, new_run_folder
from shaped_control.commands.modes.compute import DESIGNS, study
from shaped_control.commands.modes.figures import plot_poles, plot_responses
from shaped_control.commands.modes.report import (
    closed_loop_modes_table,
    comparison_table,
    findings,
    modes_json,
    report_markdown,
    write_design_params,
)
from shaped_control.core.errors import ConfigError, require_non_negative
from shaped_control.core.metrics import DEFAULT_SETTLE_S

_SHAPER_TYPES = shaper_names(none=False)


DESCRIPTION = (
    "Compute the closed-loop poles of the plant with the scenario's controller (the "
    "exact discrete-time loop at the control period, s = ln(z)/dt; the SMC linearised "
    "inside its boundary layer at the target): frequency, damping and the mode shape "
    "on each mass. Then simulate unshaped, the scenario's mode, the closed-loop "
    "structural mode and the multi-mode design (structural mode convolved with the "
    "loop's own pole pairs), measure them in one shared residual window, and write a "
    "report (Markdown, pole map, responses of both masses, JSON) into a run folder."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``modes``."""
    add_params_file_option(
        parser,
        "scenario name or ROS 2 params file (default: the parameter table's defaults, "
        "the paper's PID + ZV)",
    )
    add_param_option(parser, "override a parameter, e.g. -p controller.kp=300 (repeatable)")
    parser.add_argument(
        "--type", default="zv", choices=_SHAPER_TYPES, metavar="TYPE",
        help="shaper type of every mode designed (default zv; one of "
        + ", ".join(_SHAPER_TYPES) + ")",
    )  # fmt: skip
    parser.add_argument(
        "--write", metavar="FILE",
        help="write a params file (.yaml) of the scenario with the design of --modes",
    )  # fmt: skip
    parser.add_argument(
        "--modes", choices=tuple(DESIGNS), metavar="WHICH",
        help="what --write designs: closed-loop (the structural mode and the loop's own "
        "pairs) or structural (that mode alone)",
    )  # fmt: skip
    add_out_option(parser)
    add_settle_option(
        parser,
        "open the shared residual window S s after the longest shaper ends "
        f"(default {DEFAULT_SETTLE_S:g})",
    )
    add_json_option(parser, "print the results as JSON")


def _check_write_options(args: argparse.Namespace) -> Path | None:
    """The file ``--write`` names (None without it); ConfigError for a bad combination."""
    if args.modes is not None and args.write is None:
        raise ConfigError("--modes says what --write designs: give --write FILE too")
    if args.write is None:
        return None
    if args.modes is None:
        raise ConfigError("--write needs --modes closed-loop (or --modes structural)")
    path = Path(args.write)
    if path.suffix not in {".yaml", ".yml"}:
        raise ConfigError(f"--write {args.write!r}: expected a .yaml file (a ROS 2 params file)")
    if not path.parent.is_dir():
        raise ConfigError(f"--write {args.write!r}: the folder {str(path.parent)!r} does not exist")
    return path


# -- tables and sentences -----------------------------------------------------------------


# -- the report ---------------------------------------------------------------------------


# -- the params file ----------------------------------------------------------------------


# -- the command --------------------------------------------------------------------------


def run(args: argparse.Namespace) -> int:
    """Study the closed loop of ``args`` into a new run folder; print what it found."""
    write = _check_write_options(args)
    require_non_negative("settle_s", args.settle_s, "the residual window")
    out = Path(args.out)
    check_out(out)
    result = study(args.params_file, args.param, args.type, args.settle_s)
    if write is not None:
        write_design_params(write, result, args.modes, args.type)
    folder = new_run_folder(out, f"modes-{result.label}"[:60])
    progress(f"writing the report into {folder} ...")
    figures = [
        plot_poles(result, folder / "poles.png").name,
        plot_responses(result, folder / "responses.png").name,
    ]
    (folder / "report.md").write_text(report_markdown(result, args.type, figures))
    as_json = modes_json(result, folder, write)
    (folder / "modes.json").write_text(json_text(as_json) + "\n")
    if args.json:
        print(json_text(as_json))
        return 0
    dt = result.run.scenario.dt_s
    print(f"closed-loop modes of {result.label} (exact discrete-time loop at {dt:g} s):")
    print(closed_loop_modes_table(result.modes))
    for note in result.notes:
        print(f"note: {note}")
    print()
    print(comparison_table(result))
    print()
    for line in findings(result, args.type):
        print(line)
    if write is not None:
        print(f"\nwrote {write} ({args.modes} design)")
    print(f"\nwritten: {folder}/ (report.md, poles.png, responses.png, modes.json)")
    return 0
