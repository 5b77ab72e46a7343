"""The work of `run`: run scenarios, write a run folder with bags, metrics, plots and a summary.

A run folder ``runs/<UTC time>-<label>/`` holds one sub-folder per scenario (its bag
``<scenario>_bag/`` when run over the graph, ``metrics.json`` and a PNG figure), plus
``summary.txt``, ``summary.json`` and ``comparison.png`` for all of them.

Every scenario is resolved and checked (by the parameter table, and by rcl for the graph)
before any runs, and the run folder is made only then. A run that fails or is interrupted
leaves no partial scenario folder: the folder goes if nothing finished, else it keeps the
finished scenarios and says in ``INCOMPLETE.txt`` what stopped it.
"""

from __future__ import annotations

import argparse
import shutil
import signal
import sys
import time
from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from shaped_control import __version__
from shaped_control.bag.analysis import load_run
from shaped_control.commands._shared.metrics_report import shaping_effect, summary_table
from shaped_control.commands._shared.output import json_text
from shaped_control.commands._shared.run_figures import (
    plot_comparison,
    plot_run,
    scenario_title,
)
from shaped_control.commands._shared.run_folder import new_run_folder, unique_names
from shaped_control.core.errors import ConfigError, ShapedControlError
from shaped_control.core.metrics import Metrics, RunSignals, compare_metrics, compute_metrics
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import simulate

if TYPE_CHECKING:
    from shaped_control.nodes.live import LiveServer

#: How a run over the graph is described in its reports.
GRAPH_ENGINE = "ROS 2 node graph (lockstep, recorded to MCAP)"


def graph_signals(
    scenario_file: Path,
    folder: Path,
    live: LiveServer | None = None,
    values: Mapping[str, Mapping[str, Any]] | None = None,
) -> RunSignals:
    """Run the scenario over the composed graph, recorded; the signals come from the bag.

    ``live``: a live server the graph's topics are forwarded to (a new session per run).
    ``values``: ``{node: {name: value}}`` on top of the file (as ``Graph`` takes them).

    SIGINT and SIGTERM stop the graph cleanly (its bag finished) and then raise
    KeyboardInterrupt; the previous handlers are back afterwards.
    """
    from shaped_control.nodes.graph import Graph  # noqa: PLC0415 (rclpy: graph runs only)
    from shaped_control.nodes.spin import stop_on_signals  # noqa: PLC0415 (the same)

    bag_dir = folder / f"{folder.name}_bag"
    recorder = {"output_dir": str(folder), "run_name": bag_dir.name}
    quiet = ["--ros-args", "--log-level", "warn"]  # the progress line says what matters
    previous = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    stop = stop_on_signals()
    try:
        if live is not None:
            live.new_session()
        with Graph(
            scenario_file, values=values, args=quiet, recorder=recorder, stop=stop, live=live
        ) as graph:
            result = graph.run()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if stop.signum is not None:
        raise KeyboardInterrupt
    if not result.finished:
        raise ShapedControlError(f"the graph stopped before the end of {scenario_file.name}")
    print(f" {result.cycles_per_s:.0f} steps/s:", end="", file=sys.stderr, flush=True)
    return load_run(bag_dir).signals


class Measured(NamedTuple):
    """One scenario's run: its signals and how long it took (wall, s)."""

    signals: RunSignals
    wall_s: float


def _measured_offline(
    stems: Sequence[str], scenarios: Sequence[Scenario], settle_s: float
) -> dict[str, Measured]:
    """Each scenario simulated offline (a fraction of a second each), checked measurable.

    A scenario whose metrics cannot be computed (say, the shaper outlasts the wait), or
    scenarios that share no residual window, are refused here, before anything runs: the
    graph's lockstep run equals the simulator.
    """
    measured = {}
    for stem, scenario in zip(stems, scenarios, strict=True):
        started = time.monotonic()
        run = simulate(scenario).signals()
        try:
            compute_metrics(run, settle_s=settle_s)
        except ShapedControlError as error:
            raise ConfigError(f"scenario {stem}: {error}") from None
        measured[stem] = Measured(run, time.monotonic() - started)
    try:
        compare_metrics({stem: m.signals for stem, m in measured.items()}, settle_s)
    except ShapedControlError as error:
        raise ConfigError(f"scenarios {', '.join(stems)}: {error}") from None
    return measured


def _measured_graph(path: Path, sub: Path, live: LiveServer | None) -> Measured:
    """Run the scenario over the graph into ``sub``; its signals come from its bag."""
    started = time.monotonic()
    try:
        run = graph_signals(path, sub, live)
    except BaseException:
        print(file=sys.stderr)  # end the progress line
        raise
    return Measured(run, time.monotonic() - started)


def _write_metrics(folder: Path, metrics: dict[str, Metrics]) -> None:
    """Each scenario's ``metrics.json``: its metrics in the window the runs share."""
    for stem, result in metrics.items():
        (folder / stem / "metrics.json").write_text(json_text(result.to_dict()) + "\n")


def abandon_run(
    folder: Path,
    failed: str,
    finished: dict[str, RunSignals],
    settle_s: float,
    error: BaseException,
) -> None:
    """Leave no partial scenario folder behind; say what stopped the run and what is kept.

    The finished scenarios get their metrics, compared among themselves.
    """
    shutil.rmtree(folder / failed, ignore_errors=True)
    why = "interrupted" if isinstance(error, KeyboardInterrupt) else " ".join(str(error).split())
    if not finished:
        shutil.rmtree(folder, ignore_errors=True)
        print(f"removed {folder}: no scenario finished", file=sys.stderr)
        return
    _write_metrics(folder, compare_metrics(finished, settle_s))
    (folder / "INCOMPLETE.txt").write_text(
        f"This run stopped during {failed}: {why}\nfinished: {', '.join(finished)}\n"
        "(no summary: the finished scenarios' folders hold their bags, metrics and plots)\n"
    )
    print(f"{folder} keeps {', '.join(finished)}; see INCOMPLETE.txt", file=sys.stderr)


def run_scenarios(
    args: argparse.Namespace,
    names: Sequence[str],
    paths: Sequence[Path],
    scenarios: Sequence[Scenario],
    live: LiveServer | None,
) -> int:
    """Run and measure every scenario, then write the run folder's summary."""
    stems = unique_names(paths)
    offline = _measured_offline(stems, scenarios, args.settle_s)
    label = "paper" if not args.scenarios else "-".join(stems)[:60]
    folder = new_run_folder(Path(args.out), label + ("-offline" if args.offline else ""))
    how = "offline simulator" if args.offline else GRAPH_ENGINE
    print(f"run folder: {folder}\nengine: {how}", file=sys.stderr)
    signals: dict[str, RunSignals] = {}
    for index, (path, stem) in enumerate(zip(paths, stems, strict=True), start=1):
        try:
            done = offline[stem] if args.offline else None
            signals[stem] = _run_one(path, folder / stem, f"[{index}/{len(paths)}]", done, live,
                                     scenarios[index - 1])  # fmt: skip
        except BaseException as error:
            abandon_run(folder, stem, signals, args.settle_s, error)
            raise
    metrics = compare_metrics(signals, args.settle_s)
    _write_metrics(folder, metrics)
    report, as_json = _write_summary(folder, how, paths, metrics, args.settle_s)
    for stem, scenario in zip(stems, scenarios, strict=True):  # again, in the shared window
        window = metrics[stem].residual.window_s
        plot_run(signals[stem], scenario_title(stem, scenario), folder / stem / f"{stem}.png",
                 window)  # fmt: skip
    plot_comparison(signals, folder / "comparison.png", metrics, f"{label} ({how})")
    if args.json:
        print(json_text(as_json["scenarios"]))
    else:
        print(report.split("\n", 2)[2].rstrip())
        print(f"\nwritten: {folder}/ (summary, comparison.png, one folder per scenario)")
    return 0


def _run_one(  # noqa: PLR0917 (the report's inputs, named at the call)
    path: Path,
    sub: Path,
    counter: str,
    done: Measured | None,
    live: LiveServer | None,
    scenario: Scenario,
) -> RunSignals:
    """One scenario into its folder ``sub``: run over the graph (unless ``done``), plotted.

    Its figure shades its own residual window: what an interrupted run keeps. A finished
    run's figures are drawn again in the window the scenarios share.
    """
    sub.mkdir()
    stem = sub.name
    print(f"{counter} {stem}: running ...", end="", file=sys.stderr, flush=True)
    if done is None:
        done = _measured_graph(path, sub, live)
    steps = len(done.signals.t_s)
    print(
        f" {steps} steps ({steps * scenario.dt_s:.2f} s of sim time) in {done.wall_s:.1f} s",
        file=sys.stderr,
    )
    plot_run(done.signals, scenario_title(stem, scenario), sub / f"{stem}.png")
    return done.signals


def _write_summary(
    folder: Path, how: str, paths: Sequence[Path], metrics: Mapping[str, Metrics], settle_s: float
) -> tuple[str, dict[str, Any]]:
    """``summary.txt`` and ``summary.json`` of the run folder; their text and data."""
    header = (
        f"shaped_control {__version__}, {how}, "
        f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC; scenarios: "
        + ", ".join(str(p) for p in paths)
        + f"; the runs share one residual window, opened {settle_s:g} s after the "
        "longest shaper has finished"
    )
    report = "\n".join([header, "", summary_table(metrics), "", *shaping_effect(metrics)])
    (folder / "summary.txt").write_text(report.rstrip() + "\n")
    as_json = {
        "units": "m for errors and vibration, N for effort, ms for saturated_ms, s for times, "
        "fraction for saturated_fraction",
        "scenarios": {name: m.to_dict() for name, m in metrics.items()},
    }
    (folder / "summary.json").write_text(json_text(as_json) + "\n")
    return report, as_json
