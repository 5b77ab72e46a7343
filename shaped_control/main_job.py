"""The main job: run scenarios, write a run folder with bags, metrics, plots and a summary.

A run folder ``runs/<UTC time>-<label>/`` holds one sub-folder per scenario (its bag
``<scenario>_bag/`` when run over the graph, ``metrics.json`` and a PNG figure), plus
``summary.txt``, ``summary.json`` and ``comparison.png`` for all of them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from shaped_control import __version__
from shaped_control.config import resolve_run, scenario_path
from shaped_control.core.errors import ShapedControlError
from shaped_control.core.metrics import Metrics, RunSignals, compute_metrics
from shaped_control.core.simulation import simulate
from shaped_control.report import plot_comparison, plot_run, shaping_effect, summary_table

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


def _signals_graph(scenario_file: Path, folder: Path) -> RunSignals:
    """Run the scenario over the composed graph, recorded; the signals come from the bag."""
    from shaped_control.bag.analysis import load_run
    from shaped_control.nodes.graph import Graph

    bag_dir = folder / f"{scenario_file.stem}_bag"
    recorder = {"output_dir": str(folder), "run_name": bag_dir.name}
    quiet = ["--ros-args", "--log-level", "warn"]  # the progress line says what matters
    with Graph(scenario_file, args=quiet, recorder=recorder) as graph:
        result = graph.run()
    if not result.finished:
        raise ShapedControlError(f"the graph stopped before the end of {scenario_file.name}")
    print(f" {result.cycles_per_s:.0f} steps/s:", end="", file=sys.stderr, flush=True)
    return load_run(bag_dir).signals


def run_main_job(args: argparse.Namespace) -> int:
    """Handler of `shaped-control run`."""
    names = list(args.scenarios) or list(PAPER_SCENARIOS)
    paths = [scenario_path(name) for name in names]
    scenarios = [resolve_run([path]).scenario for path in paths]  # refuse bad ones first
    label = "paper" if not args.scenarios else "-".join(p.stem for p in paths)[:60]
    folder = new_run_folder(Path(args.out), label + ("-offline" if args.offline else ""))
    how = "offline simulator" if args.offline else "ROS 2 node graph (lockstep, recorded to MCAP)"
    print(f"run folder: {folder}\nengine: {how}", file=sys.stderr)
    metrics: dict[str, Metrics] = {}
    signals: dict[str, RunSignals] = {}
    for index, (path, scenario) in enumerate(zip(paths, scenarios, strict=True), start=1):
        stem = path.stem
        sub = folder / stem
        sub.mkdir()
        started = time.monotonic()
        print(f"[{index}/{len(paths)}] {stem}: running ...", end="", file=sys.stderr, flush=True)
        run = simulate(scenario).signals() if args.offline else _signals_graph(path, sub)
        steps = len(run.t_s)
        print(
            f" {steps} steps ({steps * scenario.dt_s:.2f} s of sim time) "
            f"in {time.monotonic() - started:.1f} s",
            file=sys.stderr,
        )
        result = compute_metrics(run, settle_s=args.settle_s)
        metrics[stem], signals[stem] = result, run
        (sub / "metrics.json").write_text(json.dumps(result.to_dict(), indent=2) + "\n")
        plot_run(run, stem, sub / f"{stem}.png")
    header = (
        f"shaped_control {__version__}, {how}, "
        f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC; scenarios: "
        + ", ".join(str(p) for p in paths)
        + f"; residual window opens {args.settle_s:g} s after the shaper"
    )
    report = "\n".join([header, "", summary_table(metrics), "", *shaping_effect(metrics)])
    (folder / "summary.txt").write_text(report.rstrip() + "\n")
    as_json = {
        "units": "m for errors and vibration, N for effort, fraction for saturated_fraction",
        "scenarios": {name: m.to_dict() for name, m in metrics.items()},
    }
    (folder / "summary.json").write_text(json.dumps(as_json, indent=2) + "\n")
    plot_comparison(signals, folder / "comparison.png")
    if args.json:
        print(json.dumps(as_json["scenarios"], indent=2))
    else:
        print(report.split("\n", 2)[2].rstrip())
        print(f"\nwritten: {folder}/ (summary, comparison.png, one folder per scenario)")
    return 0
