"""`shaped-control analyze`: the metrics of recorded bags, side by side, with figures."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from pathlib import Path

from shaped_control.bag.analysis import MissingLimitError, RecordedRun, load_run
from shaped_control.commands._shared.labels import COMPARISON, bag_labels, numbered
from shaped_control.commands._shared.metrics_report import summary_table
from shaped_control.commands._shared.options import (
    add_json_option,
    add_plots_options,
    add_settle_option,
    check_table_options,
)
from shaped_control.commands._shared.output import file_name, json_text, plot_folder
from shaped_control.commands._shared.run_figures import plot_comparison, plot_run
from shaped_control.core.errors import BagError, ConfigError, ShapedControlError
from shaped_control.core.metrics import Metrics, RunSignals, compare_metrics, compute_metrics

DESCRIPTION = (
    "Compute, from each bag alone, the tracking errors of m1 and m2 against the unshaped "
    "and the shaped reference, the residual vibration of m2 (deflection and tool "
    "position), the peak effort and command, the saturation and the shaper's delay; "
    "print them side by side and write paper-style PNG figures. Bags given together "
    "are measured in one shared residual window and over their common duration."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``analyze``."""
    parser.add_argument("bags", nargs="+", metavar="BAG", help="MCAP file or rosbag2 folder")
    add_json_option(parser, "print the metrics as JSON keyed by bag path")
    add_plots_options(parser, "folder for the PNGs (default: the folder holding the first bag)")
    parser.add_argument(
        "--umax", type=float, default=None, metavar="N",
        help="actuator limit [N] (default: the tighter limit in the bag's run information)",
    )  # fmt: skip
    add_settle_option(parser)


def _warn(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr)


def _warn_about(run: RecordedRun) -> None:
    """Say what a user must know before trusting a bag's metrics."""
    bag = run.path
    end = float(run.signals.t_s[-1])
    if run.truncated:
        _warn(f"{bag} was never finished (a killed recorder?): analysed up to its last "
              f"complete chunk, t = {end:.3f} s")  # fmt: skip
    if run.ends_early:
        _warn(f"{bag} ends at t = {end:.3f} s, before the shaped trajectory ends at "
              f"{run.planned_end_s:.3f} s: the metrics cover a partial run")  # fmt: skip
    if run.dropped_samples:
        _warn(f"{bag}: {run.dropped_samples} samples lack a topic and are skipped")
    for note in run.notes:
        _warn(f"{bag}: {note}")


#: The options that name a parameter of the table, checked by its row (--umax 1e308
#: broke the figures).
TABLE_OPTIONS = {"--umax": ("controller", "umax_n")}


def run(args: argparse.Namespace) -> int:
    """Measure the bags of ``args``; print the metrics, write the figures."""
    check_table_options(args, TABLE_OPTIONS)
    folder = None if args.no_plots else plot_folder(args.plots, args.bags)
    labels = bag_labels(args.bags)
    signals = {label: _signals(bag, args) for bag, label in zip(args.bags, labels, strict=True)}
    try:
        metrics = compare_metrics(signals, settle_s=args.settle_s)
    except ShapedControlError as error:
        raise BagError(f"bags {', '.join(args.bags)}: {error}") from None
    written = [] if folder is None else _figures(signals, metrics, folder)
    if args.json:
        keys = numbered(args.bags)
        print(
            json_text(
                {key: metrics[label].to_dict() for key, label in zip(keys, labels, strict=True)}
            )
        )
        return 0
    print(summary_table(metrics))
    if len(labels) > 1:
        for label, bag in zip(labels, args.bags, strict=True):
            print(f"{label}: {bag}")
    for path in written:
        print(f"plot: {path}")
    return 0


def _signals(bag: str, args: argparse.Namespace) -> RunSignals:
    """The signals of one bag, measurable alone; what a user must know said first."""
    try:
        recorded = load_run(bag, umax_n=args.umax)
    except MissingLimitError as error:
        raise ConfigError(f"{error}: give it with --umax N") from None
    _warn_about(recorded)
    try:
        compute_metrics(recorded.signals, settle_s=args.settle_s)
    except ShapedControlError as error:
        raise BagError(f"bag {bag}: {error}") from None
    return recorded.signals


def _figures(
    signals: Mapping[str, RunSignals], metrics: Mapping[str, Metrics], folder: Path
) -> list[Path]:
    """Each bag's figure and, for several, their comparison, in the window the table uses."""
    written = []
    for label, run_signals in signals.items():
        path = folder / f"{file_name(label)}_analysis.png"
        window = metrics[label].residual.window_s
        written.append(plot_run(run_signals, f"{label} (from the bag)", path, window))
    if len(signals) > 1:
        path = folder / f"{COMPARISON}_analysis.png"
        written.append(plot_comparison(signals, path, metrics, "analyze"))
    return written
