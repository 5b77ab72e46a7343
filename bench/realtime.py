"""Realtime: the share of control periods served, ours and a bare ring, separate and composed.

Ours, separate: the four node executables, each a process of its own, in realtime mode at
the control rate (pid_zv's parameters); composed: the ``graph`` executable, the four nodes
in one process. The ring: a plant whose wall-clock timer publishes the measured state
every period and a controller that answers each state with an effort, no maths; two
processes, or both nodes in one. Either way a counting process (at a real-time priority
above the nodes', COUNTER_SCHED, where permitted) subscribes to ``/plant/measured`` and
``/plant/effort`` and counts, after a warm-up, the states answered by an effort that came
in a window (an effort whose stamp is no state's, such as a controller's zero effort at a
time-out, and a repeat for a state already answered do not count): served = count /
(window x rate). The counter also takes the lateness of each effort after its state: its
arrival time less the stamp of the state it answers (the plant stamps the state with the
wall-clock time its tick was scheduled for, and so does the ring), so the tick's own
lateness, the state's publication, the controller and two DDS hops. Per rate, two more
rows run ours with the realtime knobs KNOBS against ours without them, separate and
composed. The harness keeps every round, so the worst round stands beside the median.
Each run has a DDS domain of its own.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy

from bench.harness import Comparison

ROOT = Path(__file__).resolve().parents[1]
#: The realtime knobs the "knobs" rows give each node (a refused policy: a warning, no knob).
KNOBS = ["--sched", "fifo:50", "--gc-off-loop"]
#: The composed graph's knobs: KNOBS, and its process pinned to the last CPU (measured: the
#: one configuration in which every composed round at 1 kHz held 99 % on the shared machine).
COMPOSED_KNOBS = [*KNOBS, "--cpu-affinity", str(max(os.sched_getaffinity(0)))]
#: Plant time (s) a realtime run of ours lasts: longer than any warm-up and window.
RUN_S = 3600.0
#: The counting process's policy, above the nodes' (where the platform permits it): the
#: instrument must not be the process the load starves, as it was under SCHED_OTHER.
COUNTER_SCHED = ("fifo", 60)


def realtime_arguments(rate_hz: float) -> list[str]:
    """The ROS arguments of ours in realtime at ``rate_hz``, for as long as the bench runs.

    pid_zv's run ends when its move is over and the plant has settled (8,815 steps at
    1 kHz): a plant of its own then stops ticking, and a window that a slow start-up
    pushed past that end lost its last periods. RUN_S keeps the plant going.
    """
    return ["--ros-args", "--params-file", str(ROOT / "config" / "pid_zv.yaml"),
            "-p", "mode:=realtime", "-p", f"control_period_s:={1.0 / rate_hz:.9f}",
            "-p", f"plant:duration_s:={RUN_S}"]  # fmt: skip


def _served(
    side: str, rate_hz: float, domain: int, warmup_s: float, window_s: float
) -> tuple[float, dict[str, float]]:
    """One run: start ``side``'s processes, count efforts, stop them.

    Returns the share served and the lateness of the efforts after their states (µs:
    p50, p99, max).
    """
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    period = f"{1.0 / rate_hz:.9f}"
    bin_dir = Path(sys.executable).parent
    args = realtime_arguments(rate_hz)
    knobs = (COMPOSED_KNOBS if "composed" in side else KNOBS) if side.endswith(" knobs") else []
    if side in ("ours", "ours knobs"):
        commands = [
            [str(bin_dir / name), *knobs, *args]
            for name in ("plant", "controller", "shaper", "trajectory")
        ]
    elif side in ("ours composed", "ours composed knobs"):
        commands = [[str(bin_dir / "graph"), "--keep-running", *knobs, *args]]
    else:
        roles = ("ring-plant", "ring-controller") if side == "ring" else ("ring-both",)
        commands = [[sys.executable, "-m", "bench.realtime", role, period] for role in roles]
    counter = [sys.executable, "-m", "bench.realtime", "count", str(warmup_s), str(window_s)]
    counted = count_beside(commands, counter, env)
    share = min(1.0, counted.pop("count") / (window_s * rate_hz))
    return share, counted


def count_beside(
    commands: list[list[str]], counter: list[str], env: dict[str, str]
) -> dict[str, float]:
    """Start ``commands``, run ``counter``, stop them; its last line, JSON with a count."""
    processes = [
        subprocess.Popen(c, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for c in commands
    ]
    try:
        done = subprocess.run(
            counter, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120, check=True
        )
        return json.loads(done.stdout.strip().splitlines()[-1])
    finally:
        for process in processes:
            process.send_signal(signal.SIGINT)
        for process in processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()


def comparisons(rates_hz: list[float], warmup_s: float, window_s: float) -> list[Comparison]:
    """Per control rate: ours as separate processes against the ring, and both composed."""
    found = []
    sides = (("separate processes", "ours", "bare ring, 2 processes", "ring"),
             ("composed", "ours composed", "bare ring, 1 process", "ring composed"),
             (f"separate processes, {' '.join(KNOBS)}", "ours knobs", "ours, no knobs",
              "ours"),
             (f"composed, {' '.join(COMPOSED_KNOBS)}", "ours composed knobs",
              "ours composed, no knobs", "ours composed"))  # fmt: skip
    for index, rate in enumerate(rates_hz):
        half_us = 0.5e6 / rate
        for offset, (label, ours, reference, ring) in enumerate(sides):
            domain = 150 + index * 8 + offset * 2
            found.append(
                Comparison(
                    name=f"realtime, {label}, {rate:g} Hz",
                    unit="share of periods",
                    ours=lambda r=rate, d=domain, s=ours: _served(s, r, d, warmup_s, window_s),
                    references={
                        reference: lambda r=rate, d=domain + 1, s=ring: _served(
                            s, r, d, warmup_s, window_s
                        )
                    },
                    target=f">= 0.99 of periods every round, p99 lateness <= {half_us:g} us",
                    target_ratio=0.0,
                    target_value=0.99,
                    target_worst=True,
                    limits={"lateness_p99_us": half_us},
                    notes=f"efforts counted on /plant/effort over {window_s:g} s after "
                    f"{warmup_s:g} s; lateness: the effort's arrival at the counter after its "
                    "state's stamp",
                )
            )
    return found


def _node(*names: str):  # rclpy's types, imported here only
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    context = rclpy.Context()
    rclpy.init(context=context)
    nodes = [Node(name, context=context) for name in names]
    executor = EventsExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    return context, nodes, executor


def _ring(role: str, period_s: float) -> None:
    """The ring's plant (a timer publishes states), controller (answers each) or both."""
    from sensor_msgs.msg import JointState

    from shaped_control import wire
    from shaped_control.nodes.qos import CHAIN_QOS

    both = role == "ring-both"
    names = ["ring_plant", "ring_controller"] if both else [role.replace("-", "_")]
    context, nodes, executor = _node(*names)
    if both or role == "ring-plant":
        publisher = nodes[0].create_publisher(JointState, wire.MEASURED, CHAIN_QOS)
        state = JointState(name=["m1"], position=[0.0], velocity=[0.0])

        period_ns = round(period_s * 1e9)

        def tick() -> None:  # stamped with its scheduled time, as the plant stamps its ticks
            scheduled = time.time_ns() + timer.time_until_next_call() - period_ns
            state.header.stamp.sec, state.header.stamp.nanosec = divmod(scheduled, 10**9)
            publisher.publish(state)

        timer = nodes[0].create_timer(period_s, tick)
    if both or role == "ring-controller":
        node = nodes[-1]
        effort_pub = node.create_publisher(JointState, wire.EFFORT, CHAIN_QOS)
        effort = JointState(name=["m1"], effort=[0.0])

        def answer(measured: JointState) -> None:
            effort.header.stamp = measured.header.stamp
            effort_pub.publish(effort)

        node.create_subscription(JointState, wire.MEASURED, answer, CHAIN_QOS)
    stop = threading.Event()  # SIGINT inside a callback of the C++ executor is not raised
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    while context.ok() and not stop.is_set():
        executor.spin_once(timeout_sec=0.1)


def counter_node(name: str) -> tuple[Any, Any]:
    """The counting process's node and executor, its threads at COUNTER_SCHED if permitted."""
    from shaped_control.nodes import realtime_knobs

    _, (node,), executor = _node(name)
    policy, priority = COUNTER_SCHED
    realtime_knobs.apply(realtime_knobs.Knobs(policy=policy, priority=priority))
    return node, executor


def _count(warmup_s: float, window_s: float) -> None:
    """Count the efforts that answer a state, arrived in the window, and their lateness.

    The counter reads the states too: an effort counts if its stamp is a state's (the
    controller's zero efforts, stamped when it times out, answer none), once per state.
    """
    from shaped_control import wire
    from shaped_control.bag import schemas
    from shaped_control.nodes.qos import CHAIN_QOS

    node, executor = counter_node("bench_counter")
    states: set[int] = set()  # the stamps of the states published
    efforts: dict[int, int] = {}  # stamp: the lateness (ns) of its first effort

    def stamp_ns(m: object) -> int:
        return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec

    def arrived(m: object) -> None:
        stamp = stamp_ns(m)
        efforts.setdefault(stamp, time.time_ns() - stamp)

    for topic, callback in ((wire.MEASURED, lambda m: states.add(stamp_ns(m))),
                            (wire.EFFORT, arrived)):  # fmt: skip
        kind = schemas.message_class(wire.TOPIC_TYPES[topic])
        node.create_subscription(kind, topic, callback, CHAIN_QOS)
    deadline = time.monotonic() + 60.0
    while states.isdisjoint(efforts) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    for window in (warmup_s, window_s):
        efforts.clear()
        end = time.monotonic() + window
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
    answered = [late for stamp, late in efforts.items() if stamp in states]
    print(json.dumps({"count": len(answered), **_lateness_us(answered)}))


def _lateness_us(late_ns: list[int]) -> dict[str, float]:
    """The p50, p99 and maximum of the latenesses (µs); none without efforts."""
    if not late_ns:
        return {}
    p50, p99 = numpy.percentile(late_ns, [50.0, 99.0]) / 1e3
    return {"lateness_p50_us": p50, "lateness_p99_us": p99, "lateness_max_us": max(late_ns) / 1e3}


def main(argv: list[str]) -> None:
    """Child process: ``count WARMUP_S WINDOW_S`` or ``ring-plant|-controller|-both PERIOD_S``."""
    if argv[0] == "count":
        _count(float(argv[1]), float(argv[2]))
    else:
        _ring(argv[0], float(argv[1]))


if __name__ == "__main__":
    main(sys.argv[1:])
