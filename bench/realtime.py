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
(window x rate).
The lateness is the plant's own: each state's first effort's arrival at the plant less
the state's stamp (the plant stamps the state with the wall-clock time its tick was
scheduled for, and so does the ring), so the tick's own lateness, the state's
publication, the controller and both hops (``core.lateness``). Our plant publishes it
in its /diagnostics, p50 / p99 / max over the efforts since its last status (one a
second); the ring's plant measures it with the same code and publishes it the same way.
The counter reads the statuses that cover part of the window: the p50 is their p50s'
median, the p99 their worst p99 (an upper bound of the window's: if no second has more
than 1 % of its efforts later than x, neither has the window), the max their max. The
counter's own lateness (an effort's arrival at the counter less its state's stamp, one
more hop and the counter's wake-up) stays as ``counter_lateness_p99_us``. Per rate, two
more rows run ours with the realtime knobs KNOBS against ours without them, separate and
composed. The harness keeps every round, so the worst round stands beside the median.
Each run has a DDS domain of its own.
"""

from __future__ import annotations

import json
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy

from bench.harness import Comparison
from shaped_control.core.lateness import KEYS as LATENESS_KEYS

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
#: Wall time (s) the counter waits, after its window, for the plant's status that covers
#: the window's end (one a second; generous: a loaded machine delays it).
STATUS_WAIT_S = 10.0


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
                    f"{warmup_s:g} s; lateness: each state's first effort's arrival at the "
                    "plant after the state's stamp, from the plant's /diagnostics (p99: the "
                    "worst status's, one a second); counter_lateness_p99_us: at the counter",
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
        _ring_plant(nodes[0], period_s)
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


def _ring_plant(node: Any, period_s: float) -> None:
    """The ring's plant: states on a timer; the efforts' lateness taken as our plant does.

    As the plant's: the effort read raw on arrival, its lateness on the node's clock
    (``core.lateness``), published in /diagnostics every DIAGNOSTICS_PERIOD_S.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.clock import Clock, ClockType
    from sensor_msgs.msg import JointState

    from shaped_control import wire
    from shaped_control.core.lateness import Lateness
    from shaped_control.nodes import diagnostics, messages
    from shaped_control.nodes.plant import DIAGNOSTICS_PERIOD_S
    from shaped_control.nodes.qos import CHAIN_QOS, DIAGNOSTICS_QOS

    publisher = node.create_publisher(JointState, wire.MEASURED, CHAIN_QOS)
    state = JointState(name=["m1"], position=[0.0], velocity=[0.0])
    period_ns = round(period_s * 1e9)
    lateness = Lateness(2 * max(1, round(DIAGNOSTICS_PERIOD_S * 1e9 / period_ns)), period_ns)
    sent = [-1]  # the stamp of the latest state (-1: none yet)

    def tick() -> None:  # stamped with its scheduled time, as the plant stamps its ticks
        scheduled = time.time_ns() + timer.time_until_next_call() - period_ns
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(scheduled, 10**9)
        sent[0] = scheduled
        publisher.publish(state)

    def arrived(data: bytes) -> None:
        read = messages.read_effort(data)
        if not isinstance(read, messages.MessageFault) and sent[0] >= 0:
            lateness.arrived(read[0], node.get_clock().now().nanoseconds, sent[0])

    timer = node.create_timer(period_s, tick)
    node.create_subscription(JointState, wire.EFFORT, arrived, CHAIN_QOS, raw=True)
    status_pub = node.create_publisher(DiagnosticArray, wire.DIAGNOSTICS, DIAGNOSTICS_QOS)
    node.create_timer(
        DIAGNOSTICS_PERIOD_S,
        lambda: diagnostics.publish(
            node, status_pub, diagnostics.OK, "running", lateness.summary_us()
        ),
        clock=Clock(clock_type=ClockType.STEADY_TIME),
    )


def counter_node(name: str) -> tuple[Any, Any]:
    """The counting process's node and executor, its threads at COUNTER_SCHED if permitted."""
    from shaped_control.nodes import realtime_knobs

    _, (node,), executor = _node(name)
    policy, priority = COUNTER_SCHED
    realtime_knobs.apply(realtime_knobs.Knobs(policy=policy, priority=priority))
    return node, executor


def _count(warmup_s: float, window_s: float) -> None:
    """Count the efforts that answer a state, arrived in the window; read the lateness.

    The counter reads the states too: an effort counts if its stamp is a state's (the
    controller's zero efforts, stamped when it times out, answer none), once per state.
    It reads the plant's lateness from the statuses on /diagnostics that cover part of
    the window (waiting, after it, for the one that covers its end), and takes its own.
    """
    from shaped_control import wire
    from shaped_control.bag import schemas
    from shaped_control.nodes.qos import CHAIN_QOS, DIAGNOSTICS_QOS

    node, executor = counter_node("bench_counter")
    states: set[int] = set()  # the stamps of the states published
    efforts: dict[int, int] = {}  # stamp: the lateness (ns) of its first effort
    statuses: list[tuple[int, dict[str, float]]] = []  # the plant's lateness: stamp, values

    def stamp_ns(m: Any) -> int:
        return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec

    def arrived(m: Any) -> None:
        stamp = stamp_ns(m)
        efforts.setdefault(stamp, time.time_ns() - stamp)

    def reported(m: Any) -> None:
        for status in m.status:
            values = {v.key: v.value for v in status.values}
            if LATENESS_KEYS[0] in values:
                statuses.append((stamp_ns(m), {k: float(values[k]) for k in LATENESS_KEYS}))

    for topic, callback in ((wire.MEASURED, lambda m: states.add(stamp_ns(m))),
                            (wire.EFFORT, arrived), (wire.DIAGNOSTICS, reported)):  # fmt: skip
        kind = schemas.message_class(wire.TOPIC_TYPES[topic])
        qos = DIAGNOSTICS_QOS if topic == wire.DIAGNOSTICS else CHAIN_QOS
        node.create_subscription(kind, topic, callback, qos)
    deadline = time.monotonic() + 60.0
    while states.isdisjoint(efforts) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    for window in (warmup_s, window_s):
        efforts.clear()
        start_ns, end = time.time_ns(), time.monotonic() + window
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
    end_ns, counted = time.time_ns(), dict(efforts)
    deadline = time.monotonic() + STATUS_WAIT_S
    while all(t < end_ns for t, _ in statuses) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    answered = [late for stamp, late in counted.items() if stamp in states]
    mine = (
        dict(zip(("counter_lateness_p50_us", "counter_lateness_p99_us"),
                 numpy.percentile(answered, [50.0, 99.0]) / 1e3, strict=True))
        if answered else {}
    )  # fmt: skip
    plant = _plant_lateness(statuses, start_ns, end_ns)
    print(json.dumps({"count": len(answered), **plant, **mine}))


def _plant_lateness(
    statuses: list[tuple[int, dict[str, float]]], start_ns: int, end_ns: int
) -> dict[str, float]:
    """The lateness (µs) from the plant's statuses that cover part of [start_ns, end_ns).

    A status stamped t covers the efforts since the one before, (t - its period, t]: p50
    the median of their p50s, p99 the worst p99 (and the median one, a typical second's),
    max the max; none without statuses.
    """
    from shaped_control.nodes.plant import DIAGNOSTICS_PERIOD_S

    span_ns = round(DIAGNOSTICS_PERIOD_S * 1e9)
    covering = [v for t, v in statuses if start_ns < t < end_ns + span_ns and v[LATENESS_KEYS[3]]]
    if not covering:
        return {}
    p50, p99, top = ([v[key] for v in covering] for key in LATENESS_KEYS[:3])
    return {"lateness_p50_us": statistics.median(p50), "lateness_p99_us": max(p99),
            "lateness_p99_median_us": statistics.median(p99), "lateness_max_us": max(top),
            "lateness_statuses": len(covering)}  # fmt: skip


def main(argv: list[str]) -> None:
    """Child process: ``count WARMUP_S WINDOW_S`` or ``ring-plant|-controller|-both PERIOD_S``."""
    if argv[0] == "count":
        _count(float(argv[1]), float(argv[2]))
    else:
        _ring(argv[0], float(argv[1]))


if __name__ == "__main__":
    main(sys.argv[1:])
