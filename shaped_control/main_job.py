"""The main job: run scenarios, write a run folder with bags, metrics, plots and a summary.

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
from contextlib import ExitStack
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from shaped_control import __version__
from shaped_control.config import resolve_run, scenario_path
from shaped_control.core.errors import ConfigError, ShapedControlError
from shaped_control.core.metrics import Metrics, RunSignals, compare_metrics, compute_metrics
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import simulate
from shaped_control.report import (
    json_text,
    plot_comparison,
    plot_run,
    shaping_effect,
    summary_table,
)

if TYPE_CHECKING:
    from shaped_control.nodes.live import LiveServer

#: The paper's four cases: feedback alone, and feedback with its shaper.
PAPER_SCENARIOS = ("pid_unshaped", "pid_zv", "smc_unshaped", "smc_zvd")


def new_run_folder(parent: Path, label: str) -> Path:
    """A fresh, clearly named folder for one run (UTC time, never reused)."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    folder = parent / f"{stamp}-{label}"
    suffix = 1
    while folder.exists():
        suffix += 1
        folder = parent / f"{stamp}-{label}-{suffix}"
    folder.mkdir(parents=True)
    return folder


def unique_names(paths: Sequence[Path]) -> list[str]:
    """Each scenario's folder name: its file's stem, a repeat numbered (``pid_zv-2``)."""
    names: list[str] = []
    for path in paths:
        name, n = path.stem, 1
        while name in names:
            n += 1
            name = f"{path.stem}-{n}"
        names.append(name)
    return names


def check_graph_files(paths: Sequence[Path]) -> None:
    """Have rcl read every scenario file as the graph will, before any runs."""
    from shaped_control.nodes.spin import check_ros_arguments, require_ros_environment

    require_ros_environment()
    for path in paths:
        try:
            check_ros_arguments(["graph", "--ros-args", "--params-file", str(path)])
        except ConfigError as error:
            raise ConfigError(f"scenario {path}: {error}") from None


def check_out(out: Path) -> None:
    """Refuse a parent folder for run folders that is, or lies under, a file."""
    blocked = next((p for p in (out, *out.parents) if p.exists() and not p.is_dir()), None)
    if blocked is not None:
        raise ConfigError(f"--out {str(out)!r}: {str(blocked)!r} is a file, not a folder")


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
    from shaped_control.bag.analysis import load_run
    from shaped_control.nodes.graph import Graph
    from shaped_control.nodes.spin import stop_on_signals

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


def run_main_job(args: argparse.Namespace) -> int:
    """Handler of `shaped-control run`."""
    names = list(args.scenarios) or list(PAPER_SCENARIOS)
    paths = [scenario_path(name) for name in names]
    scenarios = [resolve_run([path]).scenario for path in paths]  # refuse bad ones first
    if not args.offline:
        check_graph_files(paths)
    check_out(Path(args.out))
    with ExitStack() as stack:
        live = None if args.live is None else stack.enter_context(_live_server(args))
        return _run_scenarios(args, names, paths, scenarios, live)


def _live_server(args: argparse.Namespace) -> LiveServer:
    """The live view of ``run --live``: one server for every scenario, said on stderr."""
    if args.offline:
        raise ConfigError("--live serves the ROS 2 graph's topics: leave out --offline")
    from shaped_control.nodes.live import LiveServer

    server = LiveServer(args.live)
    print(f"live view: {server.url} (Foxglove: Open connection)", file=sys.stderr)
    return server


def _run_scenarios(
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
    how = "offline simulator" if args.offline else "ROS 2 node graph (lockstep, recorded to MCAP)"
    print(f"run folder: {folder}\nengine: {how}", file=sys.stderr)
    signals: dict[str, RunSignals] = {}
    for index, (path, stem) in enumerate(zip(paths, stems, strict=True), start=1):
        sub = folder / stem
        try:
            sub.mkdir()
            counter = f"[{index}/{len(paths)}]"
            print(f"{counter} {stem}: running ...", end="", file=sys.stderr, flush=True)
            done = offline[stem] if args.offline else _measured_graph(path, sub, live)
            run = done.signals
            steps = len(run.t_s)
            print(
                f" {steps} steps ({steps * scenarios[index - 1].dt_s:.2f} s of sim time) "
                f"in {done.wall_s:.1f} s",
                file=sys.stderr,
            )
            plot_run(run, stem, sub / f"{stem}.png")
        except BaseException as error:
            abandon_run(folder, stem, signals, args.settle_s, error)
            raise
        signals[stem] = run
    metrics = compare_metrics(signals, args.settle_s)
    _write_metrics(folder, metrics)
    header = (
        f"shaped_control {__version__}, {how}, "
        f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC; scenarios: "
        + ", ".join(str(p) for p in paths)
        + f"; the runs share one residual window, opened {args.settle_s:g} s after the "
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
    plot_comparison(signals, folder / "comparison.png")
    if args.json:
        print(json_text(as_json["scenarios"]))
    else:
        print(report.split("\n", 2)[2].rstrip())
        print(f"\nwritten: {folder}/ (summary, comparison.png, one folder per scenario)")
    return 0
