"""Realtime: where the lost periods go, from one traced run (separate or composed).

``python -m bench.realtime_profile [--composed] [--rate HZ] [--seconds S] [KNOB ...]``
runs ours in realtime mode, as four processes or as ``graph``, each node process wrapped
by a tracer that records, with the wall clock (``time.time_ns``, the clock of the
stamps): every plant tick (start, end, the state's stamp, the periods it integrated,
the main thread's run-queue wait from ``/proc/thread-self/schedstat``), every other
callback of the loop nodes (start, end), every effort the controller publishes (its
time and stamp) and every garbage collection (``gc.callbacks``). A counting process
records each effort's arrival and stamp over the window (at the bench counter's
real-time priority, ``bench.realtime.COUNTER_SCHED``). The periods the window should
have served that it did not are then split by where they were lost: at the plant (a
tick integrated more than one period: the timer skipped the others, put down to a
collection in the plant's process since the tick before, else to the run queue if the
thread waited there for more than half a period, else to the executor if other
callbacks ran for more than half a period, else unexplained), at the controller (a state with no
effort) or on the way to the counter. It prints the profile as a table (``--json``:
JSON). KNOB: the realtime knobs, e.g. ``--sched fifo:50 --gc-off-loop``.
"""

from __future__ import annotations

import argparse
import atexit
import gc
import itertools
import json
import os
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy

from bench.realtime import count_beside, realtime_arguments

#: Wall time (s) from the first effort to the window: the start-up (discovery, the first
#: references) is over by then even on a loaded machine.
WARMUP_S = 5.0
#: The traced methods of the loop nodes: (module, class, method).
CALLBACKS = (
    ("plant", "PlantNode", "_on_effort"),
    ("plant", "PlantNode", "publish_diagnostics"),
    ("controller", "ControllerNode", "_on_measured"),
    ("controller", "ControllerNode", "_on_reference"),
    ("controller", "ControllerNode", "_on_timer"),
    ("controller", "ControllerNode", "publish_diagnostics"),
    ("shaper", "ShaperNode", "_on_raw"),
    ("shaper", "ShaperNode", "publish_diagnostics"),
    ("trajectory", "TrajectoryNode", "_on_timer"),
    ("trajectory", "TrajectoryNode", "publish_diagnostics"),
)


class Trace:
    """What one node process records; written as JSON to ``path`` at exit."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.ticks: list[tuple[int, int, int, int, int]] = []  # start, end, stamp, periods, wait
        self.calls: list[tuple[int, int]] = []  # other callbacks: start, end
        self.efforts: list[tuple[int, int]] = []  # published: time, stamp
        self.gcs: list[tuple[int, int]] = []  # start, end
        self._gc_start = 0
        self._stamp = -1
        self._schedstat = os.open("/proc/thread-self/schedstat", os.O_RDONLY)

    def run_queue_ns(self) -> int:
        """The calling thread's time spent waiting on a run queue so far (ns)."""
        return int(os.pread(self._schedstat, 128, 0).split()[1])

    def on_gc(self, phase: str, _info: dict[str, Any]) -> None:
        """gc.callbacks: the start and end of each collection."""
        if phase == "start":
            self._gc_start = time.time_ns()
        else:
            self.gcs.append((self._gc_start, time.time_ns()))

    def dump(self) -> None:
        """Write what was recorded."""
        fields = {"ticks": self.ticks, "calls": self.calls, "efforts": self.efforts}
        self.path.write_text(json.dumps({**fields, "gcs": self.gcs}))


def _traced_call(trace: Trace, method: Callable[..., Any]) -> Callable[..., Any]:
    def traced(self: Any, *args: Any) -> Any:
        start = time.time_ns()
        try:
            return method(self, *args)
        finally:
            trace.calls.append((start, time.time_ns()))

    return traced


def _install(trace: Trace) -> None:
    """Wrap the loop nodes' callbacks, the plant's tick and the effort's publication."""
    import importlib

    from shaped_control.nodes import messages

    for module, cls, name in CALLBACKS:
        owner = getattr(importlib.import_module(f"shaped_control.nodes.{module}"), cls)
        setattr(owner, name, _traced_call(trace, getattr(owner, name)))
    plant = importlib.import_module("shaped_control.nodes.plant").PlantNode
    controller = importlib.import_module("shaped_control.nodes.controller").ControllerNode
    tick, publish, fill = plant._on_tick, controller._publish_effort, messages.MeasuredWriter.fill

    def traced_fill(self: Any, time_ns: int, measured: Any) -> bytes:
        trace._stamp = time_ns  # the plant's one MeasuredWriter: the state's stamp
        return fill(self, time_ns, measured)

    def traced_tick(self: Any) -> None:
        start, wait, steps, trace._stamp = time.time_ns(), trace.run_queue_ns(), self.step_index, -1
        tick(self)
        trace.ticks.append((start, time.time_ns(), trace._stamp, self.step_index - steps, wait))

    def traced_publish(self: Any, stamp_ns: int) -> None:
        trace.efforts.append((time.time_ns(), stamp_ns))
        publish(self, stamp_ns)

    messages.MeasuredWriter.fill = traced_fill
    plant._on_tick, controller._publish_effort = traced_tick, traced_publish
    gc.callbacks.append(trace.on_gc)
    atexit.register(trace.dump)


def _node_main(name: str, out: str, argv: list[str]) -> None:
    """A traced node process: ``node NAME OUT_JSON ARGS...`` (NAME: plant ... or graph)."""
    import importlib

    _install(Trace(Path(out)))
    module = importlib.import_module(f"shaped_control.nodes.{name}")
    status = module.main([name, *argv])
    sys.exit(status)


def _count_main(warmup_s: float, window_s: float, out: str) -> None:
    """The traced counter: every effort's arrival and stamp over the window."""
    from bench.realtime import counter_node
    from shaped_control import wire
    from shaped_control.bag import schemas
    from shaped_control.nodes.qos import CHAIN_QOS

    node, executor = counter_node("profile_counter")
    arrivals: list[tuple[int, int]] = []

    def arrived(m: Any) -> None:
        arrivals.append((time.time_ns(), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec))

    kind = schemas.message_class(wire.TOPIC_TYPES[wire.EFFORT])
    node.create_subscription(kind, wire.EFFORT, arrived, CHAIN_QOS)
    deadline = time.monotonic() + 60.0
    while not arrivals and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    window = []
    for span in (warmup_s, window_s):
        arrivals.clear()
        window = [time.time_ns()]
        end = time.monotonic() + span
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        window.append(time.time_ns())
    Path(out).write_text(json.dumps({"window": window, "arrivals": arrivals}))
    print(json.dumps({"count": len(arrivals)}))


def record(composed: bool, rate_hz: float, seconds: float, knobs: list[str], folder: Path) -> None:
    """Run ours traced, its traces and the counter's in ``folder``."""
    env = dict(os.environ, ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", "131"))
    args = realtime_arguments(rate_hz)
    me = [sys.executable, "-m", "bench.realtime_profile"]
    names = ["graph"] if composed else ["plant", "controller", "shaper", "trajectory"]
    extra = ["--keep-running"] if composed else []
    commands = [
        [*me, "node", name, str(folder / f"{name}.json"), *extra, *knobs, *args] for name in names
    ]
    count_beside(
        commands, [*me, "count", str(WARMUP_S), str(seconds), str(folder / "counter.json")], env
    )


def _within(rows: Any, start: int, end: int, column: int = 0) -> Any:
    """The rows of an (n, k) array whose ``column`` lies in [start, end)."""
    rows = numpy.asarray(rows, dtype=numpy.int64).reshape(-1, max(1, numpy.shape(rows)[-1]))
    if rows.size == 0:
        return rows
    keep = (rows[:, column] >= start) & (rows[:, column] < end)
    return rows[keep]


def _overlap_ns(intervals: Any, start: int, end: int) -> int:
    """How long the (start, end) rows of ``intervals`` cover of [start, end) (ns)."""
    if len(intervals) == 0:
        return 0
    spans = numpy.asarray(intervals, dtype=numpy.int64)
    return int(numpy.clip(numpy.minimum(spans[:, 1], end) - numpy.maximum(spans[:, 0], start),
                          0, None).sum())  # fmt: skip


def _skip_causes(plant: dict[str, Any], period_ns: int, window: list[int]) -> Counter[str]:
    """The periods the plant's timer skipped in the window, by cause (see the docstring).

    A tick that integrated n periods skipped n - 1; the cause is looked for between the
    end of the tick before and the start of this one.
    """
    ticks = _within(plant["ticks"], *window)
    ticks = ticks[ticks[:, 3] > 0]  # the ticks that published a state
    causes: Counter[str] = Counter()
    for before, tick in itertools.pairwise(ticks):
        lost = int(tick[3]) - 1
        if lost < 1:
            continue
        start, end = int(before[1]), int(tick[0])
        if _overlap_ns(plant["gcs"], start, end) > 0:
            causes["gc in the plant process"] += lost
        elif tick[4] - before[4] > period_ns // 2:
            causes["run queue (the CPU went to another process)"] += lost
        elif _overlap_ns(plant["calls"], start, end) > period_ns // 2:
            causes["executor busy with other callbacks"] += lost
        else:
            causes["timer late, none of these (its thread or DDS's waited)"] += lost
    return causes


def _quantiles_us(values: Any) -> str:
    if len(values) == 0:
        return "-"
    p50, p99 = numpy.percentile(values, [50.0, 99.0]) / 1e3
    return f"{p50:.0f} / {p99:.0f} / {numpy.max(values) / 1e3:.0f}"


def analyse(folder: Path, composed: bool, rate_hz: float) -> dict[str, Any]:
    """The profile of a recorded run: lost periods by cause, latenesses, collections."""
    traces = {p.stem: json.loads(p.read_text()) for p in folder.glob("*.json")}
    counter = traces.pop("counter")
    window, period_ns = counter["window"], round(1e9 / rate_hz)
    plant = traces["graph" if composed else "plant"]
    controller = traces["graph" if composed else "controller"]
    expected = round((window[1] - window[0]) / period_ns)
    ticks = _within(plant["ticks"], *window)
    states = {int(s) for s in ticks[ticks[:, 3] > 0][:, 2]}
    published = {int(s): int(t) for t, s in controller["efforts"] if s in states}
    arrived = {int(s): int(t) for t, s in counter["arrivals"]}
    causes = _skip_causes(plant, period_ns, window)
    causes["plant: none of the above (the window's edges)"] = (
        expected - len(states) - sum(causes.values())
    )
    causes["controller: a state with no effort"] = len(states) - len(published)
    zero = sum(
        1 for t, s in controller["efforts"] if window[0] <= t < window[1] and s not in states
    )
    causes["on the way to the counter"] = len(set(published) - set(arrived))
    tick_rows = {int(r[2]): r for r in ticks}
    wake = [int(r[0]) - int(r[2]) for r in ticks if r[3] > 0]
    answer = [published[s] - int(tick_rows[s][0]) for s in published]
    hop = [arrived[s] - published[s] for s in published if s in arrived]
    late = [arrived[s] - s for s in states if s in arrived]
    gcs = {n: numpy.diff(_within(t["gcs"], *window), axis=1) for n, t in traces.items()}
    return {
        "expected": expected,
        "controller_zero_efforts": zero,  # its timer's, at a time-out: stamps of no state
        "served": len(set(arrived) & states) / expected,
        "lost_by_cause": dict(causes),
        "lateness_us": {"tick after its stamp": _quantiles_us(wake),
                        "effort published after the tick": _quantiles_us(answer),
                        "effort at the counter after its publication": _quantiles_us(hop),
                        "effort at the counter after its state's stamp": _quantiles_us(late)},
        "gc": {n: f"{len(d)} collections, max {d.max() / 1e3 if len(d) else 0:.0f} us"
               for n, d in gcs.items()},
    }  # fmt: skip


def _table(profile: dict[str, Any]) -> str:
    lost = sum(profile["lost_by_cause"].values())
    head = f"served {profile['served']:.4f} of {profile['expected']} periods; lost {lost}"
    lines = [head, "", "| lost periods: cause | periods | share of the lost |", "|---|---|---|"]
    for cause, count in profile["lost_by_cause"].items():
        lines.append(f"| {cause} | {count} | {count / lost if lost else 0:.0%} |")
    lines.append(
        f"(the controller's zero efforts at a time-out: {profile['controller_zero_efforts']})"
    )
    lines += ["", "| lateness (µs) | p50 / p99 / max |", "|---|---|"]
    lines += [f"| {what} | {value} |" for what, value in profile["lateness_us"].items()]
    lines += ["", *(f"gc, {name}: {text}" for name, text in profile["gc"].items())]
    return "\n".join(lines)


def main(argv: list[str]) -> None:
    """The command line (see the module's docstring), or a traced child process."""
    if argv and argv[0] == "node":
        _node_main(argv[1], argv[2], argv[3:])
        return
    if argv and argv[0] == "count":
        _count_main(float(argv[1]), float(argv[2]), argv[3])
        return
    parser = argparse.ArgumentParser(prog="python -m bench.realtime_profile")
    parser.add_argument("--composed", action="store_true")
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--json", action="store_true")
    options, knobs = parser.parse_known_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        record(options.composed, options.rate, options.seconds, knobs, Path(folder))
        profile = analyse(Path(folder), options.composed, options.rate)
    print(json.dumps(profile, indent=1) if options.json else _table(profile))


if __name__ == "__main__":
    main(sys.argv[1:])
