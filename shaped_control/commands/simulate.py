"""`shaped-control simulate`: one scenario offline (no ROS), its metrics printed."""

from __future__ import annotations

import argparse
from pathlib import Path

from shaped_control.commands._shared.metrics_report import summary_table
from shaped_control.commands._shared.options import (
    add_json_option,
    add_param_option,
    add_params_file_option,
    add_settle_option,
)
from shaped_control.commands._shared.output import figure_path, json_text
from shaped_control.commands._shared.run_figures import plot_run, scenario_title
from shaped_control.config import command_run, scenario_names
from shaped_control.core.metrics import compute_metrics
from shaped_control.core.simulation import simulate

DESCRIPTION = (
    "Offline closed-loop simulation with the node graph's lockstep semantics. Without "
    "--params-file the defaults are the paper's PID + ZV scenario."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``simulate``."""
    add_params_file_option(
        parser, "scenario name (" + ", ".join(scenario_names()) + ") or ROS 2 params file"
    )
    add_param_option(parser, "override a parameter, e.g. -p shaper.type=zvd (repeatable)")
    add_json_option(parser, "print the metrics as JSON")
    parser.add_argument(
        "--plot", metavar="FILE",
        help="write the tracking-error and effort figure to FILE (.png, .pdf, .svg, ...; "
        "a folder: FILE/<scenario>.png)",
    )  # fmt: skip
    add_settle_option(parser)


def run(args: argparse.Namespace) -> int:
    """Simulate the scenario of ``args``; print its metrics (and write its figure)."""
    config = command_run(args.params_file, args.param)
    name = Path(args.params_file).stem if args.params_file else "defaults"
    plot = None if args.plot is None else figure_path("--plot", Path(args.plot), name)
    result = simulate(config.scenario)
    metrics = compute_metrics(result.signals(), settle_s=args.settle_s)
    if plot is not None:
        title = scenario_title(name, config.scenario, [f"-p {p}" for p in args.param or ()])
        plot_run(result.signals(), f"{title} (offline simulation)", plot,
                 metrics.residual.window_s)  # fmt: skip
    if args.json:
        print(json_text(metrics.to_dict()))
    else:
        print(summary_table({name: metrics}))
        if plot is not None:
            print(f"plot: {plot}")
    return 0
