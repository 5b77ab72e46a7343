"""`shaped-control analyze`: the metrics of recorded bags, side by side, with figures."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from shaped_control.bag.analysis import MissingLimitError, RecordedRun, SignalStore, load_run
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
from shaped_control.core.chunked_metrics import chunked_compare_metrics, chunked_compute_metrics
from shaped_control.core.errors import BagError, ConfigError, ShapedControlError
from shaped_control.core.metrics import Metrics, RunSignals, compare_metrics, compute_metrics

#: Beyond this many samples in a bag (200 s at 1 kHz), the bags are measured a chunk at a
#: time (``core.chunked_metrics``) and their figures drawn from FIGURE_BUCKETS buckets.
LONG_RUN_SAMPLES = 200_000
#: A long run's figures keep, of each bucket of samples, its first and last sample and the
#: ones where a plotted line (the errors, the deflection, |effort|) is lowest and highest.
FIGURE_BUCKETS = 2_000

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
    end = run.store.last_s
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
    recorded = {label: _recorded(bag, args) for bag, label in zip(args.bags, labels, strict=True)}
    long = max(len(r.store) for r in recorded.values()) > LONG_RUN_SAMPLES
    try:
        if long:  # streamed, and drawn from the samples that keep each line's extremes
            metrics = chunked_compare_metrics(
                {label: r.store for label, r in recorded.items()}, settle_s=args.settle_s
            )
            signals = {label: figure_signals(r.store) for label, r in recorded.items()}
        else:
            signals = {label: r.signals for label, r in recorded.items()}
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


def _recorded(bag: str, args: argparse.Namespace) -> RecordedRun:
    """One bag's run, measurable alone; what a user must know about it said first."""
    try:
        recorded = load_run(bag, umax_n=args.umax)
    except MissingLimitError as error:
        raise ConfigError(f"{error}: give it with --umax N") from None
    _warn_about(recorded)
    try:
        if len(recorded.store) > LONG_RUN_SAMPLES:
            chunked_compute_metrics(recorded.store, settle_s=args.settle_s)
        else:
            compute_metrics(recorded.signals, settle_s=args.settle_s)
    except ShapedControlError as error:
        raise BagError(f"bag {bag}: {error}") from None
    return recorded


def figure_signals(store: SignalStore, buckets: int = FIGURE_BUCKETS) -> RunSignals:
    """The samples of a long run its figures draw (see FIGURE_BUCKETS), in order."""
    size = max(1, -(-len(store) // buckets))
    parts = []
    for chunk in store.chunks(size * max(1, 65_536 // size)):  # no bucket across two chunks
        lines = (
            chunk.x1 - chunk.raw_pos, chunk.x2 - chunk.raw_pos, chunk.x1 - chunk.shaped_pos,
            chunk.x2 - chunk.x1, chunk.x2 - chunk.shaped_pos, np.abs(chunk.effort_n),
        )  # fmt: skip
        n = len(chunk.t_s)
        starts = np.arange(0, n, size)
        picks = [starts, np.minimum(starts + size, n) - 1]
        for line in lines:
            picks += _extremes(line, size)
        keep = np.unique(np.concatenate(picks))
        parts.append({name: getattr(chunk, name)[keep] for name in _FIGURE_SIGNALS})
    columns = {name: np.concatenate([part[name] for part in parts]) for name in _FIGURE_SIGNALS}
    return RunSignals(**columns, umax_n=store.umax_n)


_FIGURE_SIGNALS = ("t_s", "raw_pos", "shaped_pos", "x1", "x2", "effort_n")


def _extremes(line: np.ndarray, size: int) -> list[np.ndarray]:
    """The index of the lowest and of the highest value in each bucket of ``size``."""
    full = len(line) - len(line) % size
    body = line[:full].reshape(-1, size)
    base = np.arange(0, full, size)
    found = [base + body.argmin(axis=1), base + body.argmax(axis=1)]
    if full < len(line):
        tail = line[full:]
        found.append(full + np.array([tail.argmin(), tail.argmax()]))
    return found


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
