"""Analysis of a long bag: ``load_run`` + metrics against rosbags reading and decoding.

The bag is made, not recorded (a ten-minute recording takes longer than ten minutes
here): an offline run of pid_zv over the bag's length (the move out over a sixth of it
or 100 s, twice that of wait, the move back, then rest) gives every step's values, and each of the
graph's six loop topics is written at every step, 1 kHz, as the graph writes it: real
CDR (the bytes the nodes' message writers publish), with each step's stamp and
values put at their fixed offsets, through BagWriter, with the run information. Each side
runs in a process of its own, which reports its time and its peak resident memory.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from bench.harness import Comparison, progress
from shaped_control import wire

ROOT = Path(__file__).resolve().parents[1]
TOPICS = (wire.REFERENCE_RAW, wire.REFERENCE_SHAPED, wire.TRUTH)


def _run_values(seconds: float) -> tuple[dict, object]:
    """The run's parameters and its offline result, over ``seconds``."""
    from shaped_control.config import resolve_run
    from shaped_control.core.simulation import simulate

    move = min(seconds / 6, 100.0)  # a trajectory lasts 500 s at most: then the plant rests
    values = {
        "trajectory": {"start_delay_s": 0.5, "ramp_s": move, "wait_s": 2 * move, "return_s": move,
                       "hold_s": 1.0},
        "plant": {"duration_s": seconds},
    }  # fmt: skip
    run = resolve_run([ROOT / "config" / "pid_zv.yaml"], values=values)
    return run.values, simulate(run.scenario)


def _rows(template: bytes, type_name: str, stamps: np.ndarray, columns: dict) -> np.ndarray:
    """Messages (n, len) from ``template``: each row's stamp and values set in place."""
    from shaped_control.bag.cdr import decode_joint_state, decode_joint_trajectory_point
    from shaped_control.bag.columns import layout

    rows = np.tile(np.frombuffer(template, dtype=np.uint8), (len(stamps), 1))
    seconds, nanoseconds = np.divmod(stamps, wire.NS_PER_S)
    rows[:, 4:8] = seconds.astype("<i4").view(np.uint8).reshape(-1, 4)
    rows[:, 8:12] = nanoseconds.astype("<u4").view(np.uint8).reshape(-1, 4)
    if columns:
        decode = (
            decode_joint_state if type_name.startswith("sensor") else decode_joint_trajectory_point
        )
        fields = layout(template, decode(template), type_name)
        for (field, index), value in columns.items():
            at = fields[field][0] + 8 * index
            rows[:, at : at + 8] = (
                np.ascontiguousarray(value, dtype="<f8").view(np.uint8).reshape(-1, 8)
            )
    return rows


def make_bag(path: Path, seconds: float) -> int:
    """Write the synthetic bag of ``seconds`` at 1 kHz (see the module docstring)."""
    from bench.writer import step_messages
    from shaped_control.bag.analysis import run_info_record
    from shaped_control.bag.writer import BagWriter

    params, result = _run_values(seconds)
    n = len(result.t_s)
    stamps = np.arange(n, dtype=np.int64) * 1_000_000
    templates = dict(step_messages())
    ref, shaped, state, effort = result.reference, result.shaped, result.state, result.effort_n
    measured = result.measured
    columns = {
        wire.CLOCK: {},
        wire.REFERENCE_RAW: {("position", 0): ref[:, 0], ("velocity", 0): ref[:, 1]},
        wire.REFERENCE_SHAPED: {("position", 0): shaped[:, 0], ("velocity", 0): shaped[:, 1]},
        wire.MEASURED: {("position", 0): measured[:, 0], ("velocity", 0): measured[:, 1]},
        wire.TRUTH: {("position", 0): state[:, 0], ("velocity", 0): state[:, 1],
                     ("position", 1): state[:, 2], ("velocity", 1): state[:, 3],
                     ("effort", 0): effort},
        wire.EFFORT: {("effort", 0): effort},
    }  # fmt: skip
    messages = {
        topic: _rows(templates[topic], wire.TOPIC_TYPES[topic], stamps, columns[topic]).tobytes()
        for topic in templates
    }
    sizes = {topic: len(templates[topic]) for topic in templates}
    wall = time.time_ns()
    with BagWriter(path) as writer:
        for topic in templates:
            writer.add_topic(topic, wire.TOPIC_TYPES[topic])
        writer.add_metadata(wire.RUN_INFO, run_info_record(params))
        write = writer.write
        for k in range(n):
            stamp = int(stamps[k])
            for topic, data in messages.items():
                size = sizes[topic]
                write(topic, data[k * size : (k + 1) * size], wall + stamp, stamp)
            if k % 60_000 == 0:
                progress(f"  making the bag: {k / 1000:.0f} of {n / 1000:.0f} s")
    return n * len(templates)


def _child(side: str, bag: Path) -> dict[str, float]:
    """Run one side in a process of its own; its seconds and peak resident memory (MB)."""
    done = subprocess.run(
        [sys.executable, "-m", "bench.analysis", side, str(bag)],
        cwd=ROOT, capture_output=True, text=True, check=False,
    )  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"analysis bench ({side}) failed: {done.stderr.strip()[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _measured(side: str, bag: Path) -> tuple[float, dict[str, float]]:
    result = _child(side, bag)
    return result["seconds"], {"peak_rss_mb": result["peak_rss_mb"], "samples": result["samples"]}


#: Issue 23: a bag of an hour or more is analysed in at most this peak resident memory.
HOUR_S, HOUR_PEAK_MB = 3600.0, 300.0


def comparisons(bag: Path, seconds: float) -> list[Comparison]:
    """The analysis comparison on the bag at ``bag`` (made first if it is not there)."""
    if not bag.exists():
        progress(f"making a {seconds:g} s bag at 1 kHz in {bag}")
        make_bag(bag, seconds)
    return [
        Comparison(
            name=f"analyze a {seconds / 60:g}-minute 1 kHz bag",
            unit="s",
            ours=lambda: _measured("ours", bag),
            references={"rosbags read + decode": lambda: _measured("rosbags", bag)},
            higher_is_better=False,
            target="faster than rosbags, flat memory"
            + (f", <= {HOUR_PEAK_MB:g} MB peak" if seconds >= HOUR_S else ""),
            target_ratio=1.0,
            limits={"peak_rss_mb": HOUR_PEAK_MB} if seconds >= HOUR_S else {},
            notes="ours: load_run + chunked_compute_metrics; rosbags: AnyReader, deserialize the "
            "three topics, collect stamp and positions; each in its own process",
        )
    ]


def _ours(bag: Path) -> int:
    """What ``analyze`` does with a long bag: ``load_run``, then its metrics a chunk at a time."""
    from shaped_control.bag.analysis import load_run
    from shaped_control.core.chunked_metrics import chunked_compute_metrics

    run = load_run(bag)
    chunked_compute_metrics(run.store)
    return len(run.store)


def _rosbags(bag: Path) -> int:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    columns: dict[str, list[tuple[int, float]]] = {topic: [] for topic in TOPICS}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = [c for c in reader.connections if c.topic in TOPICS]
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            stamp = msg.header.stamp.sec * wire.NS_PER_S + msg.header.stamp.nanosec
            if connection.topic == wire.TRUTH:
                value = (msg.position[0], msg.position[1], msg.effort[0])
            else:
                value = msg.points[0].positions[0]
            columns[connection.topic].append((stamp, value))
    return len(columns[wire.TRUTH])


def _peak_rss_mb() -> float:
    """Peak resident memory of the process (MB): VmHWM, which starts again at exec.

    ``getrusage``'s ru_maxrss does not: a child of the process that made the bag (1.4 GB
    resident) reports at least that, whatever it used itself.
    """
    for line in Path("/proc/self/status").read_text(encoding="ascii").splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # not Linux


def main(argv: list[str]) -> None:
    """Child process: ``ours|rosbags BAG``; prints its seconds, peak RSS and samples."""
    side, bag = argv[0], Path(argv[1])
    started = time.perf_counter()
    samples = _ours(bag) if side == "ours" else _rosbags(bag)
    seconds = time.perf_counter() - started
    peak = _peak_rss_mb()
    print(json.dumps({"seconds": seconds, "peak_rss_mb": peak, "samples": samples}))


if __name__ == "__main__":
    main(sys.argv[1:])
