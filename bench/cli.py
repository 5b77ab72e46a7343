"""``bench/run``: choose the comparisons and sizes, run them, print and write the results."""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

from bench import harness
from bench.figure import figure_title, ratio_figure

ROOT = Path(__file__).resolve().parents[1]
#: What each size measures: offline batches and plant steps a run, writer steps, analysis
#: bag seconds, graph steps.
SIZES = {
    "tiny": {"batches": [1, 10], "plant_steps": 2_000, "writer_steps": 200, "bag_s": 12.0,
             "graph_steps": 200, "rates_hz": [100.0], "warmup_s": 0.5, "window_s": 1.0,
             "mujoco_steps": 500, "trajectory_points": 1000, "trajectory_repeats": 5,
             "stream_hz": 1000.0},
    "full": {"batches": [1, 100, 1000, 10000], "plant_steps": 10_000_000, "writer_steps": 30_000,
             "bag_s": 600.0, "graph_steps": 5_000, "rates_hz": [200.0, 500.0, 700.0, 1000.0],
             "warmup_s": 3.0, "window_s": 5.0, "mujoco_steps": 10_000, "trajectory_points": 1000,
             "trajectory_repeats": 20, "stream_hz": 1000.0},
}  # fmt: skip
PATHS = ("offline", "writer", "analysis", "graph", "realtime", "mujoco", "command_shaper")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bench/run",
        description=(
            "Measure shaped_control's hot paths side by side with references on this machine: "
            "the offline simulator (against a plain numpy loop and a scalar loop), the "
            "recorder's writer (against the mcap Writer on the same bytes), the analysis of a "
            "long bag (against rosbags), the composed lockstep graph with and without its "
            "recorder (against a bare rclpy ring), the share of control periods separate "
            "processes serve in realtime (against a bare ring), the MuJoCo plant node composed in "
            "lockstep (against mj_step alone), the command shaper (a 6-joint trajectory of 1,000 "
            "points against a plain numpy convolution, 6 joints streamed at 1 kHz against a bare "
            "relay). Each round runs ours and the references once, in alternating order; medians "
            "and ratios at the end (ratio > 1: "
            "ours is better). Needs the project's environment (source scripts/env.sh)."
        ),
    )
    parser.add_argument(
        "--only",
        nargs="+",
        choices=PATHS,
        default=list(PATHS),
        help="paths to measure (default: all)",
    )
    parser.add_argument(
        "--size",
        choices=sorted(SIZES),
        default="full",
        help="workload size (tiny: a smoke run of a few seconds)",
    )
    parser.add_argument(
        "--rounds", type=int, default=5, help="rounds per comparison, at least 1 (default 5)"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="run folder (default runs/bench-<UTC time>)"
    )
    parser.add_argument(
        "--bag",
        type=Path,
        default=None,
        help="analysis: the synthetic bag to use, made there if missing (default: in the run "
        "folder)",
    )
    parser.add_argument(
        "--bag-seconds",
        type=float,
        default=None,
        metavar="S",
        help="analysis: the synthetic bag's length, 60 to 36000 s (default: 600, tiny: 12); "
        "3600 measures the one-hour bag",
    )
    parser.add_argument(
        "--json", action="store_true", help="print the results as JSON instead of the table"
    )
    return parser


class UsageError(Exception):
    """A bad argument: reported in one line, exit status 2."""


def _comparisons(
    paths: list[str], size: dict, out: Path, bag: Path | None
) -> list[harness.Comparison]:
    found: list[harness.Comparison] = []
    if "offline" in paths:
        from bench import offline

        found += offline.comparisons(size["batches"], size["plant_steps"])
    if "writer" in paths:
        from bench import writer

        found += writer.comparisons(size["writer_steps"])
    if "analysis" in paths:
        from bench import analysis

        found += analysis.comparisons(bag or out / "bag", size["bag_s"])
    if "graph" in paths:
        from bench import graph

        found += graph.comparisons(size["graph_steps"])
    if "realtime" in paths:
        from bench import realtime

        found += realtime.comparisons(size["rates_hz"], size["warmup_s"], size["window_s"])
    if "mujoco" in paths:
        from bench import mujoco_plant

        found += mujoco_plant.comparisons(size["mujoco_steps"])
    if "command_shaper" in paths:
        from bench import command_shaper

        found += command_shaper.comparisons(
            size["trajectory_points"],
            size["trajectory_repeats"],
            size["stream_hz"],
            size["warmup_s"],
            size["window_s"],
        )
    return found


def main(argv: list[str]) -> int:
    """Run the benchmarks: 0 when done (the targets met or not are in the output); 2: bad usage."""
    options = _parser().parse_args(argv)
    try:
        if options.rounds < 1:
            raise UsageError(f"--rounds={options.rounds} is out of range: expected at least 1")
        if options.bag_seconds is not None and not 60.0 <= options.bag_seconds <= 36_000.0:
            raise UsageError(
                f"--bag-seconds={options.bag_seconds:g} is out of range: expected 60 to 36000"
            )
        if not os.environ.get("AMENT_PREFIX_PATH"):
            raise UsageError(
                "AMENT_PREFIX_PATH is not set: run `source scripts/env.sh` first (the bench "
                "needs the ROS 2 environment)"
            )
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    from shaped_control.commands._shared.output import json_text

    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    out = options.out or ROOT / "runs" / f"bench-{stamp}"
    out.mkdir(parents=True, exist_ok=True)
    size = SIZES[options.size]
    if options.bag_seconds is not None:
        size = {**size, "bag_s": options.bag_seconds}
    comparisons = _comparisons(options.only, size, out, options.bag)
    outcomes = []
    for comparison in comparisons:
        harness.progress(f"{comparison.name}: {options.rounds} rounds")
        outcomes.append(harness.run(comparison, options.rounds))
    result = {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version(),
                    "processor": platform.processor() or platform.machine()},
        "size": options.size,
        "bag_s": size["bag_s"],
        "rounds": options.rounds,
        "started_utc": stamp,
        "comparisons": [o.to_dict() for o in outcomes],
    }  # fmt: skip
    (out / "bench.json").write_text(json_text(result) + "\n", encoding="utf-8")
    ratio_figure(result["comparisons"], out / "ratios.png", figure_title(result))
    if options.json:
        print(json_text(result))
    else:
        print(harness.table(outcomes))
        print(f"\nresults: {out / 'bench.json'}, figure: {out / 'ratios.png'}")
    return 0
