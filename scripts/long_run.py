"""The long run (issue 8, section 6): hours of sim time over the recorded graph, checked.

Runs one scenario over the composed graph in lockstep at its control rate (1 kHz in the
scenario files) with the recorder, for ``--sim-hours`` of sim time (``plant.duration_s``:
the move, then the plant at rest until the end). While it runs, a thread samples the
resident memory (VmRSS of /proc/self/status) and prints a progress line. Then it checks:

- memory stays flat: the slope of RSS against sim time after the warm-up (MB per sim hour)
  is at most ``--max-growth-mb-h``;
- no message is lost: each loop topic holds one message per step in the bag (the truth
  exactly the steps; the others may hold the answer to the state after the last step
  too), counted by the project's reader and by ``rosbags``, which must agree;
- the clock never goes backwards: /clock stamps strictly increase in the bag (both readers);
- the bag's metrics equal the offline simulation of the same values within 1e-9.

A table (or ``--json``) ends the run; exit status 0 if every check passes, 1 if one fails,
2 for bad arguments. Not part of the test suite: the full hour takes 25 to 60 minutes.
Run it with the project's environment: ``source scripts/env.sh; python scripts/long_run.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's package

from shaped_control import wire
from shaped_control.bag.analysis import load_run
from shaped_control.bag.cdr import leading_stamp_ns
from shaped_control.bag.reader import open_bag
from shaped_control.commands._shared.run_folder import new_run_folder
from shaped_control.config import resolve_run, scenario_path
from shaped_control.core.errors import ShapedControlError
from shaped_control.core.metrics import compute_metrics
from shaped_control.core.simulation import simulate
from shaped_control.nodes.usage import report

#: Topics published once per step (lockstep); the truth exactly once, the others may also
#: carry the answer to the state after the last step.
PER_STEP_TOPICS = (
    wire.CLOCK,
    wire.REFERENCE_RAW,
    wire.REFERENCE_SHAPED,
    wire.MEASURED,
    wire.EFFORT,
    wire.TRUTH,
)
#: Largest difference of any metric between the bag and the offline simulation.
METRICS_TOLERANCE = 1e-9


class _Parser(argparse.ArgumentParser):
    """Errors as one line, ``error: ...``, exit status 2."""

    def error(self, message: str) -> NoReturn:
        sys.exit(report(f"{message} (see {self.prog} --help)"))


def _positive(text: str) -> float:
    value = float(text)
    if not np.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number > 0")
    return value


def _fraction(text: str) -> float:
    value = float(text)
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a fraction 0 <= x < 1")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The command line of the long run."""
    parser = _Parser(
        prog="long_run.py",
        description=(__doc__ or "").split("\n\n")[0],
        epilog="Exit status: 0 all checks pass, 1 a check fails, 2 bad arguments.",
    )
    add = parser.add_argument
    add("--sim-hours", type=_positive, default=1.0, help="sim time to run (h, default 1.0)")
    add("--scenario", default="pid_zv", help="scenario name or params file (default pid_zv)")
    add("--out", default="runs", help="parent of the run folder (default runs)")
    add("--sample-s", type=_positive, default=5.0, help="RSS sample period (wall s, default 5)")
    add("--progress-s", type=_positive, default=60.0, help="progress period (wall s, default 60)")
    add(
        "--warmup", type=_fraction, default=0.1,
        help="fraction of the sim time left out of the RSS slope (default 0.1)",
    )  # fmt: skip
    add(
        "--max-growth-mb-h", type=_positive, default=10.0,
        help="largest RSS slope after the warm-up that counts as flat (MB/h, default 10)",
    )  # fmt: skip
    add("--json", action="store_true", help="print the results as JSON instead of the table")
    return parser


def rss_mb() -> float:
    """Resident memory of this process (MB), from /proc/self/status."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise OSError("/proc/self/status has no VmRSS line")


@dataclass(frozen=True)
class Sample:
    """One memory sample: wall time since the start (s), sim time (s), RSS (MB)."""

    wall_s: float
    sim_s: float
    rss_mb: float


class MemorySampler(threading.Thread):
    """Samples RSS and the plant's sim time every ``period_s``; prints progress lines."""

    def __init__(self, sim_s: Any, total_s: float, period_s: float, progress_s: float) -> None:
        super().__init__(daemon=True)
        self.sim_s, self.total_s = sim_s, total_s
        self.period_s, self.progress_s = period_s, progress_s
        self.samples: list[Sample] = []
        self._halt = threading.Event()
        self._begun = time.monotonic()

    def sample(self) -> Sample:
        """Take one sample now and keep it."""
        taken = Sample(time.monotonic() - self._begun, float(self.sim_s()), rss_mb())
        self.samples.append(taken)
        return taken

    def run(self) -> None:
        """Sample until stopped, printing a line every ``progress_s``."""
        printed = 0.0
        while not self._halt.wait(self.period_s):
            now = self.sample()
            if now.wall_s - printed >= self.progress_s:
                printed = now.wall_s
                rate = now.sim_s / now.wall_s * 1000.0 if now.wall_s else 0.0
                print(
                    f"t={now.sim_s:9.1f} s of {self.total_s:.0f} s "
                    f"({100.0 * now.sim_s / self.total_s:5.1f} %), {now.wall_s:7.0f} s wall, "
                    f"{rate:5.0f} steps/s, RSS {now.rss_mb:7.1f} MB",
                    file=sys.stderr,
                    flush=True,
                )

    def stop(self) -> None:
        """Stop sampling and take a last sample."""
        self._halt.set()
        self.join()
        self.sample()


def memory_growth(samples: list[Sample], warmup_s: float) -> dict[str, float]:
    """RSS at start and end (MB) and the slope after the warm-up (MB per sim hour)."""
    late = [s for s in samples if s.sim_s >= warmup_s]
    slope = float("nan")
    if len(late) >= 3 and late[-1].sim_s > late[0].sim_s:
        hours = np.array([s.sim_s for s in late]) / 3600.0
        slope = float(np.polyfit(hours, [s.rss_mb for s in late], 1)[0])
    return {
        "start_mb": samples[0].rss_mb,
        "after_warmup_mb": late[0].rss_mb if late else float("nan"),
        "end_mb": samples[-1].rss_mb,
        "peak_mb": max(s.rss_mb for s in samples),
        "slope_mb_per_h": slope,
        "samples": len(samples),
    }


def read_with_project(bag: Path) -> tuple[Counter, int]:
    """Messages per topic, and /clock stamps that do not increase, by the project's reader."""
    counts: Counter = Counter()
    backwards, last = 0, -1
    for message in open_bag(bag).messages():
        counts[message.topic] += 1
        if message.topic == wire.CLOCK:
            stamp = leading_stamp_ns(message.data)
            backwards += stamp <= last
            last = stamp
    return counts, backwards


def read_with_rosbags(bag: Path) -> tuple[Counter, int]:
    """The same counts and clock check by ``rosbags``, from the bag's own schemas."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    counts: Counter = Counter()
    backwards, last = 0, -1
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for connection, _, data in reader.messages():
            counts[connection.topic] += 1
            if connection.topic == wire.CLOCK:
                clock = reader.deserialize(data, connection.msgtype).clock
                stamp = clock.sec * wire.NS_PER_S + clock.nanosec
                backwards += stamp <= last
                last = stamp
    return counts, backwards


def _flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, float]:
    """Every number of a nested metrics dict, keyed by its dotted path."""
    flat: dict[str, float] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, name + "."))
        elif isinstance(value, list):
            flat.update({f"{name}[{i}]": float(v) for i, v in enumerate(value)})
        else:
            flat[name] = float(value)
    return flat


def metrics_difference(bag: Path, values: dict[str, dict[str, Any]], path: Path) -> dict:
    """The bag's metrics against the offline simulation of the same values."""
    recorded = compute_metrics(load_run(bag).signals).to_dict()
    offline = compute_metrics(simulate(resolve_run([path], values=values).scenario).signals())
    a, b = _flatten(recorded), _flatten(offline.to_dict())
    worst = max(a, key=lambda k: abs(a[k] - b[k]))
    return {
        "max_difference": abs(a[worst] - b[worst]),
        "worst": worst,
        "bag": recorded,
        "offline": offline.to_dict(),
    }


def _stage(what: str) -> None:
    """Say what the checks do now (for an hour of sim time each stage takes minutes)."""
    print(f"{time.strftime('%H:%M:%S')} {what} ...", file=sys.stderr, flush=True)


def _record(
    path: Path, values: dict[str, dict[str, Any]], folder: str, name: str, args: argparse.Namespace
) -> tuple[Any, list[Sample]]:
    """Run the graph recorded, sampling memory, keeping the last KEPT_STEPS of history."""
    from shaped_control.nodes.graph import KEPT_STEPS, Graph

    quiet = ["--ros-args", "--log-level", "warn"]
    recorder = {"output_dir": folder, "run_name": name}
    duration_s = values["plant"]["duration_s"]
    with Graph(path, values=values, args=quiet, recorder=recorder) as graph:
        dt_s = graph.scenario.dt_s
        sampler = MemorySampler(
            lambda: graph.plant.step_index * dt_s, duration_s, args.sample_s, args.progress_s
        )
        sampler.sample()
        sampler.start()
        result = graph.run(keep_steps=KEPT_STEPS)  # the bag holds the run: memory stays flat
        sampler.stop()
    return result, sampler.samples


def run_long(args: argparse.Namespace) -> dict[str, Any]:
    """Run the graph recorded for the sim time asked, then check it; return the results."""
    path = scenario_path(args.scenario)
    duration_s = args.sim_hours * 3600.0
    values = {"plant": {"duration_s": duration_s}}
    dt_s = resolve_run([path], values=values).scenario.dt_s  # refuse bad values before ROS
    folder = new_run_folder(Path(args.out), f"long-{path.stem}")
    bag = folder / "bag"
    print(f"run folder: {folder}; {duration_s:.0f} s of sim time", file=sys.stderr)
    result, samples = _record(path, values, str(folder), bag.name, args)
    steps = result.steps_and_run_s[0]
    print(f"{steps} steps in {result.wall_s:.0f} s wall", file=sys.stderr)
    memory = memory_growth(samples, args.warmup * duration_s)
    _stage("counting the bag's messages with the project's reader")
    ours, our_backwards = read_with_project(bag)
    _stage("counting them with rosbags")
    theirs, their_backwards = read_with_rosbags(bag)
    lost = {
        topic: ours[topic]
        for topic in PER_STEP_TOPICS
        if not (ours[topic] == steps if topic == wire.TRUTH else steps <= ours[topic] <= steps + 1)
    }
    _stage("the bag's metrics against the offline simulation")
    metrics = metrics_difference(bag, values, path)
    checks = {
        "finished": result.finished and steps == round(duration_s / dt_s),
        "memory_flat": bool(memory["slope_mb_per_h"] <= args.max_growth_mb_h),
        "no_message_lost": not lost and ours == theirs,
        "clock_increasing": our_backwards == 0 and their_backwards == 0,
        "metrics_equal_offline": metrics["max_difference"] <= METRICS_TOLERANCE,
    }
    return {
        "scenario": path.stem,
        "bag": str(bag),
        "sim_s": steps * dt_s,
        "steps": steps,
        "wall_s": result.wall_s,
        "steps_per_s": result.cycles_per_s,
        "memory": memory,
        "max_growth_mb_h": args.max_growth_mb_h,
        "counts": {"project": dict(ours), "rosbags": dict(theirs), "not_per_step": lost},
        "clock_backwards": {"project": our_backwards, "rosbags": their_backwards},
        "metrics": metrics,
        "checks": checks,
    }


def table(results: dict[str, Any]) -> str:
    """The final table of the long run."""
    memory, checks = results["memory"], results["checks"]
    mark = {True: "ok", False: "FAILED"}
    counts = results["counts"]["project"]
    lines = [
        f"long run: {results['scenario']}, {results['sim_s']:.0f} s of sim time, "
        f"{results['steps']} steps in {results['wall_s']:.0f} s wall "
        f"({results['steps_per_s']:.0f} steps/s); bag {results['bag']}",
        f"{'check':<24}{'result':<8}measured",
        "-" * 78,
        f"{'finished':<24}{mark[checks['finished']]:<8}{results['steps']} steps",
        f"{'memory flat':<24}{mark[checks['memory_flat']]:<8}RSS {memory['start_mb']:.1f} MB at "
        f"start, {memory['after_warmup_mb']:.1f} after warm-up, {memory['end_mb']:.1f} at end; "
        f"{memory['slope_mb_per_h']:.2f} MB/h (limit {results['max_growth_mb_h']:g})",
        f"{'no message lost':<24}{mark[checks['no_message_lost']]:<8}"
        + ", ".join(f"{topic} {counts.get(topic, 0)}" for topic in PER_STEP_TOPICS)
        + ("" if results["counts"]["project"] == results["counts"]["rosbags"]
           else "; rosbags counts differ: " + json.dumps(results["counts"]["rosbags"])),
        f"{'clock increasing':<24}{mark[checks['clock_increasing']]:<8}"
        f"{counts.get(wire.CLOCK, 0)} stamps, backwards: "
        f"{results['clock_backwards']['project']} (project), "
        f"{results['clock_backwards']['rosbags']} (rosbags)",
        f"{'metrics equal offline':<24}{mark[checks['metrics_equal_offline']]:<8}"
        f"max difference {results['metrics']['max_difference']:.3g} "
        f"({results['metrics']['worst']}; limit {METRICS_TOLERANCE:g})",
    ]  # fmt: skip
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run, check, print; 0 if every check passes, 1 if one fails, 2 for bad arguments."""
    args = build_parser().parse_args(argv)
    try:
        results = run_long(args)
    except ShapedControlError as error:
        return report(error)
    (Path(results["bag"]).parent / "long_run.json").write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2) if args.json else table(results))
    return 0 if all(results["checks"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
