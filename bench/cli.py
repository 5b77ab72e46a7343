"""``bench/run``: choose the comparisons and sizes, run them, print and write the results."""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bench import harness
from bench.figure import figure_title, ratio_figure
from bench.realtime import COMPOSED_KNOBS, KNOBS

ROOT = Path(__file__).resolve().parents[1]
#: What each size measures: offline batches and plant steps a run, writer steps, analysis
#: bag seconds, graph steps.
SIZES = {
    "tiny": {"batches": [1, 10], "plant_steps": 2_000, "writer_steps": 200, "bag_s": 12.0,
             "graph_steps": 200, "rates_hz": [100.0], "warmup_s": 0.5, "window_s": 1.0,
             "mujoco_steps": 500, "trajectory_points": 1000, "trajectory_repeats": 5,
             "stream_hz": 1000.0, "dask_rows": 3_000},
    "full": {"batches": [1, 100, 1000, 10000], "plant_steps": 10_000_000, "writer_steps": 30_000,
             "bag_s": 600.0, "graph_steps": 5_000, "rates_hz": [200.0, 500.0, 700.0, 1000.0],
             "warmup_s": 3.0, "window_s": 5.0, "mujoco_steps": 10_000, "trajectory_points": 1000,
             "trajectory_repeats": 20, "stream_hz": 1000.0, "dask_rows": 30_000},
}  # fmt: skip
PATHS = ("offline", "writer", "analysis", "graph", "realtime", "mujoco", "command_shaper", "dask")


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
            "relay), the Monte Carlo study on a Dask LocalCluster of 2 worker processes "
            "(against 1). Each round runs ours and the references once, in alternating order; "
            "medians and ratios at the end (ratio > 1: "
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
        "--dask-rows",
        type=int,
        default=None,
        metavar="N",
        help="dask: the Monte Carlo rows each side runs, 300 to 10000000 (default: 30000, "
        "tiny: 3000)",
    )
    parser.add_argument(
        "--rates",
        type=float,
        nargs="+",
        default=None,
        metavar="HZ",
        help="realtime: the control rates to measure, 10 to 5000 Hz each (default: 200 500 "
        "700 1000, tiny: 100)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print the results as JSON instead of the table"
    )
    return parser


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
    if "dask" in paths:
        from bench import dask_scaling

        found += dask_scaling.comparisons(size["dask_rows"])
    return found


#: Issue 23's targets: (what it asks, the comparison that measures it, the check of that
#: comparison which decides it, the reference a ratio is against, how to run it if absent).
ISSUE_TARGETS = (
    *(
        (f"offline >= 2 x plain numpy at batch {batch:,}, fresh process",
         f"offline simulate_metrics, batch {batch}, fresh process", "ratio",
         "plain numpy loop, reducing", "--size full")
        for batch in (100, 1000, 10000, 100000)
    ),
    ("offline >= 5e7 plant steps/s at batch 10,000, fresh process",
     "offline simulate_metrics, batch 10000, fresh process", "value", None, "--size full"),
    ("graph >= 0.7 x floor", "lockstep graph, composed", "ratio", "floor", ""),
    ("graph recorded >= 0.7 x floor + mcap", "lockstep graph, composed, recorded", "ratio",
     "floor + mcap", ""),
    ("graph recorded RTF >= 5 at 1 kHz", "lockstep graph, composed, recorded", "value", None, ""),
    *(
        (f"realtime 1 kHz {label}: {what}", f"realtime, {label}, 1000 Hz", check, None,
         "--size full")
        for label in ("separate processes", "composed", f"separate processes, {' '.join(KNOBS)}",
                      f"composed, {' '.join(COMPOSED_KNOBS)}")
        for what, check in (("every round >= 99 %", "value"),
                            ("p99 lateness <= half a period", "lateness_p99_us"))
    ),
    ("analysis of the one-hour bag <= 300 MB peak", "analyze a 60-minute 1 kHz bag",
     "peak_rss_mb", None, "--bag-seconds 3600"),
    ("analysis of the one-hour bag faster than rosbags", "analyze a 60-minute 1 kHz bag",
     "ratio", "rosbags read + decode", "--bag-seconds 3600"),
    ("Dask: local:2 >= 1.6 x local:1 (2 idle cores)", "Monte Carlo on Dask, local:2 vs local:1",
     "ratio", "local:1", "--only dask"),
)  # fmt: skip


def issue_targets(comparisons: list[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Each of ISSUE_TARGETS against the comparisons (as bench.json holds them).

    The last comparison of the name that has the check (and, for a ratio, the reference)
    decides; ``met`` is None where none has: not measured.
    """
    rows = []
    for target, name, key, reference, how in ISSUE_TARGETS:
        found = [
            c for c in comparisons
            if c["name"] == name and key in c.get("checks", {})
            and (reference is None or c["checks"][key]["what"] == f"ratio vs {reference}")
        ]  # fmt: skip
        row = {"target": target, "comparison": name, "check": key, "met": None, "how": how}
        if found:
            check = found[-1]["checks"][key]
            row |= {"what": check["what"], "got": check["got"], "want": check["want"],
                    "at_least": check["at_least"], "met": check["met"],
                    "run": found[-1].get("run", "")}  # fmt: skip
        rows.append(row)
    return rows


def targets_text(rows: list[Mapping[str, Any]]) -> str:
    """Issue 23's targets, one line each: met, not met, or not measured in this run."""
    lines = ["issue 23's targets:"]
    for row in rows:
        if row["met"] is None:
            shown = f"not measured in this run (bench/run {row['how']})".replace("run )", "run)")
        else:
            bound = ">=" if row["at_least"] else "<="
            shown = (f"{'met' if row['met'] else 'NOT met'}: {row['what']} {row['got']:,.4g} "
                     f"({bound} {row['want']:,.4g})")  # fmt: skip
        lines.append(f"  {row['target']}: {shown}")
    return "\n".join(lines)


def machine() -> dict[str, Any]:
    """The machine the bench ran on: CPUs and their model, memory, platform, Python."""
    found: dict[str, Any] = {
        "cpus": os.cpu_count(), "platform": platform.platform(),
        "python": platform.python_version(),
        "processor": platform.processor() or platform.machine(),
    }  # fmt: skip
    for path, key, field in (("/proc/cpuinfo", "cpu_model", "model name"),
                             ("/proc/meminfo", "memory_gb", "MemTotal")):  # fmt: skip
        with contextlib.suppress(OSError):
            for line in Path(path).read_text(encoding="ascii", errors="replace").splitlines():
                if line.startswith(field):
                    value = line.split(":", 1)[1].strip()
                    found[key] = (
                        round(int(value.split()[0]) / 2**20, 1) if key == "memory_gb" else value
                    )
                    break
    return found


def _usage_error(options: argparse.Namespace) -> str | None:
    """What is wrong with the arguments, in one line, or None."""
    if options.rounds < 1:
        return f"--rounds={options.rounds} is out of range: expected at least 1"
    if options.bag_seconds is not None and not 60.0 <= options.bag_seconds <= 36_000.0:
        return f"--bag-seconds={options.bag_seconds:g} is out of range: expected 60 to 36000"
    if options.dask_rows is not None and not 300 <= options.dask_rows <= 10_000_000:
        return f"--dask-rows={options.dask_rows} is out of range: expected 300 to 10000000"
    for rate in options.rates or []:
        if not 10.0 <= rate <= 5000.0:
            return f"--rates={rate:g} is out of range: expected 10 to 5000 Hz"
    if not os.environ.get("AMENT_PREFIX_PATH"):
        return (
            "AMENT_PREFIX_PATH is not set: run `source scripts/env.sh` first (the bench "
            "needs the ROS 2 environment)"
        )
    return None


def main(argv: list[str]) -> int:
    """Run the benchmarks: 0 when done (the targets met or not are in the output); 2: bad usage."""
    options = _parser().parse_args(argv)
    error = _usage_error(options)
    if error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    from shaped_control.commands._shared.output import json_text

    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    out = options.out or ROOT / "runs" / f"bench-{stamp}"
    out.mkdir(parents=True, exist_ok=True)
    size = SIZES[options.size]
    if options.bag_seconds is not None:
        size = {**size, "bag_s": options.bag_seconds}
    if options.dask_rows is not None:
        size = {**size, "dask_rows": options.dask_rows}
    if options.rates is not None:
        size = {**size, "rates_hz": options.rates}
    result: dict[str, Any] = {
        "machine": machine(), "size": options.size, "bag_s": size["bag_s"],
        "dask_rows": size["dask_rows"], "rounds": options.rounds, "started_utc": stamp,
    }  # fmt: skip
    outcomes = []
    for comparison in _comparisons(options.only, size, out, options.bag):
        harness.progress(f"{comparison.name}: {options.rounds} rounds")
        outcomes.append(harness.run(comparison, options.rounds))
    result["comparisons"] = [o.to_dict() for o in outcomes]
    result["issue_targets"] = issue_targets(result["comparisons"])
    (out / "bench.json").write_text(json_text(result) + "\n", encoding="utf-8")
    ratio_figure(result["comparisons"], out / "ratios.png", figure_title(result))
    if options.json:
        print(json_text(result))
    else:
        print(harness.table(outcomes))
        print("\n" + targets_text(result["issue_targets"]))
        print(f"\nresults: {out / 'bench.json'}, figure: {out / 'ratios.png'}")
    return 0
