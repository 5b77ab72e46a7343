"""The lockstep graph composed in one process, against a bare rclpy ring.

The ring has the graph's four roles as four nodes, its topics, message types and QoS, on
one context and one EventsExecutor driven by ``spin_once``, and no maths: the plant
publishes the state, the truth and ``/clock`` of step k; the trajectory answers ``/clock``
with the raw reference, the shaper answers that with the shaped one, the controller
answers the shaped reference and the state of step k with the effort, and the effort
starts step k + 1. Its recording variant adds a node that subscribes to the six topics
raw and writes the bytes with the ``mcap`` Writer. The bare ring builds its messages as
rclpy objects, preallocated and overwritten in place, as rclpy users do; the ring "on CDR
bytes" publishes and takes serialised bytes (raw subscriptions) from the package's
layouts as the graph's nodes do: a packer per message, sent through the publisher
handle's ``publish_raw`` bound once (rclpy's lowest layer over DDS). The **floor** is that
ring spun exactly as the graph spins (``spin_until_future_complete`` on the
EventsExecutor, in C++ until the last step) instead of a Python ``spin_once`` loop: what
the graph's own messages and executor cost with no package work at all, so the graph's
target is a share of it. Each run is a process of its own (a fresh context, a DDS domain
of its own), timed from the first step to the last; ``cpu_us_per_step`` is the process's
CPU time (every thread) per step, steadier than the rate on a loaded machine.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bench.harness import Comparison

ROOT = Path(__file__).resolve().parents[1]
#: The six topics of a step (``/diagnostics`` is once a second, not per step).
LOOP_TOPICS = (
    "/clock", "/reference/raw", "/reference/shaped", "/plant/measured", "/plant/truth",
    "/plant/effort",
)  # fmt: skip
#: The real-time factor the recorded graph reaches at least, at 1 kHz (issue 23).
RECORDED_RTF = 5.0


def _child(args: list[str]) -> dict[str, float]:
    """Run ``python -m bench.graph ARGS`` in a DDS domain of its own; its JSON result."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 40 + len(args)))
    done = subprocess.run(
        [sys.executable, "-m", "bench.graph", *args],
        cwd=ROOT, env=env, capture_output=True, text=True, check=False, timeout=900,
    )  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"graph bench {args} failed: {done.stderr.strip()[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _rate(args: list[str]) -> tuple[float, dict[str, float]]:
    result = _child(args)
    return result["steps_per_s"], {k: v for k, v in result.items() if k != "steps_per_s"}


def comparisons(steps: int) -> list[Comparison]:
    """Ours against the ring over ``steps`` lockstep steps, without and with recording."""
    n = str(steps)
    return [
        Comparison(
            name="lockstep graph, composed",
            unit="steps/s",
            ours=lambda: _rate(["ours", n]),
            references={
                "floor": lambda: _rate(["ring", n, "raw", "spun"]),
                "bare rclpy ring": lambda: _rate(["ring", n]),
                "ring, use_sim_time": lambda: _rate(["ring", n, "sim_time"]),
                "ring on CDR bytes": lambda: _rate(["ring", n, "raw"]),
            },
            target=">= 0.7 x floor",
            target_ratio=0.7,
            notes=f"{steps} steps of pid_zv (plant.duration_s fixed); floor: the ring on CDR "
            "bytes spun as the graph spins (spin_until_future_complete)",
        ),
        Comparison(
            name="lockstep graph, composed, recorded",
            unit="steps/s",
            ours=lambda: _rate(["ours", n, "record"]),
            references={
                "floor + mcap": lambda: _rate(["ring", n, "record", "raw", "spun"]),
                "ring + raw mcap subscriber": lambda: _rate(["ring", n, "record"]),
                "ring on CDR bytes + mcap": lambda: _rate(["ring", n, "record", "raw"]),
            },
            target=f">= 0.7 x floor + mcap, RTF >= {RECORDED_RTF:g} at 1 kHz",
            target_ratio=0.7,
            target_value=RECORDED_RTF * 1000.0,  # steps/s of a 1 kHz loop
            notes="ours: the graph's recorder node; ring: a raw subscriber writing mcap",
        ),
        *(_gc_off_loop(n, record) for record in (False, True)),
    ]


def _gc_off_loop(n: str, record: bool) -> Comparison:
    """The graph with ``--gc-off-loop`` against its floor: what the knob gives, measured."""
    flags = ["record"] if record else []
    floor = "floor + mcap" if record else "floor"
    return Comparison(
        name=f"lockstep graph, composed{', recorded' if record else ''}, --gc-off-loop",
        unit="steps/s",
        ours=lambda: _rate(["ours", n, *flags, "gc_off"]),
        references={
            floor: lambda: _rate(["ring", n, *flags, "raw", "spun"]),
            "ours, collector on": lambda: _rate(["ours", n, *flags]),
        },
        target=f">= 0.7 x {floor}" + (f", RTF >= {RECORDED_RTF:g} at 1 kHz" if record else ""),
        target_ratio=0.7,
        target_value=RECORDED_RTF * 1000.0 if record else None,
        notes="the start-up heap frozen, no automatic collection during the run (young "
        "generations once a second at the end of a step)",
    )


def _ours(steps: int, record: bool, gc_off: bool = False) -> dict[str, float]:
    """The graph over ``steps`` steps; ``gc_off``: with the ``--gc-off-loop`` knob."""
    from shaped_control.bag.reader import open_bag
    from shaped_control.nodes.graph import Graph
    from shaped_control.nodes.realtime_knobs import LoopGc

    with tempfile.TemporaryDirectory(prefix="bench-graph-") as folder:
        recorder = {"output_dir": folder, "run_name": "run"} if record else None
        values = {"plant": {"duration_s": steps / 1000.0}}
        with Graph(ROOT / "config" / "pid_zv.yaml", values=values, recorder=recorder) as graph:
            graph.process.loop_gc = LoopGc(gc_off)  # as the graph executable sets it
            graph.process.loop_gc.start()
            cpu = _cpu_of_the_run(graph.plant)
            try:
                result = graph.run()
            finally:
                graph.process.loop_gc.stop()
        done = result.steps_and_run_s[0]
        out = {
            "steps_per_s": done / result.wall_s,
            "steps": done,
            "cpu_us_per_step": (cpu[1] - cpu[0]) / done * 1e6,
        }
        if record:
            counts = {
                topic: info.count for topic, info in open_bag(Path(folder) / "run").topics().items()
            }
            out["recorded_min_per_topic"] = min(counts[t] for t in LOOP_TOPICS)
    return out


def _cpu_of_the_run(plant: Any) -> list[float]:
    """The process's CPU time (every thread) when the plant starts and when it stops.

    What the ring's CPU counts too: from the first step to the last, without the wait
    for discovery before it or the recorder's drain after it.
    """
    marks: list[float] = []

    def marked(method: Callable[[], None]) -> Callable[[], None]:
        def call() -> None:
            method()
            marks.append(time.process_time())

        return call

    plant.start, plant.stop = marked(plant.start), marked(plant.stop)
    return marks


#: Where a profiled function's time is counted, by the first of these its file path holds.
_AREAS = (
    ("spin_until_future_complete", "executor and DDS in C++ (the floor's too)"),
    ("publish_raw", "DDS writes (publish_raw)"),
    ("/rclpy/", "rclpy's Python (callback lookups; the floor's too)"),
    ("/enum.py", "enum values the executor reads (the floor's too)"),
    ("/mcap/", "mcap writer"),
    ("shaped_control/nodes/", "package: nodes"),
    ("shaped_control/core/", "package: core (laws, shaper, plant, freshness)"),
    ("shaped_control/bag/", "package: bag (CDR layouts, bag writer)"),
)


def _profile(steps: int, record: bool, top: int = 25) -> str:
    """The graph over ``steps`` steps under cProfile: where each step's microseconds go.

    Per area (own time of its functions) and the ``top`` functions by own time, in µs per
    step and calls per step. cProfile's own cost inflates every Python call (by about
    half here), so compare the rows with each other, not with the unprofiled rate.
    """
    import cProfile
    import pstats

    from shaped_control.nodes.graph import Graph

    profiler = cProfile.Profile()
    with tempfile.TemporaryDirectory(prefix="bench-graph-") as folder:
        recorder = {"output_dir": folder, "run_name": "run"} if record else None
        values = {"plant": {"duration_s": steps / 1000.0}}
        with Graph(ROOT / "config" / "pid_zv.yaml", values=values, recorder=recorder) as graph:
            profiler.enable()
            result = graph.run()
            profiler.disable()
    done = result.steps_and_run_s[0]
    rows = pstats.Stats(profiler).stats.items()  # type: ignore[attr-defined]
    per_step = 1e6 / done
    areas: dict[str, float] = {}
    for (path, _, name), (_, _, own, _, _) in rows:
        where = next((a for key, a in _AREAS if key in path or key in name), "other Python")
        areas[where] = areas.get(where, 0.0) + own * per_step
    lines = [f"{done} steps, {done / result.wall_s:.0f} steps/s under the profiler; µs/step:"]
    lines += [f"{us:8.1f}  {area}" for area, us in sorted(areas.items(), key=lambda a: -a[1])]
    lines.append(
        f"{sum(areas.values()):8.1f}  in all\n\ntop functions by own time (µs/step, calls/step):"
    )
    for (path, line, name), (_, calls, own, _, _) in sorted(rows, key=lambda r: -r[1][2])[:top]:
        where = f"{Path(path).name}:{line}" if line else "~"
        lines.append(f"{own * per_step:8.1f}  {calls / done:5.1f}  {where} {name}")
    return "\n".join(lines)


class _Fill:
    """How a ring builds its messages and reads a stamp: rclpy objects or CDR bytes."""

    def __init__(self, **parts: Callable[..., Any]) -> None:
        for name, part in parts.items():
            setattr(self, name, part)


def _rclpy_messages() -> _Fill:
    """Messages as rclpy objects, preallocated, stamp and values overwritten in place each time."""
    from array import array

    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    def set_stamp(stamp: Any, t: int) -> None:
        stamp.sec, stamp.nanosec = divmod(t, 1_000_000_000)

    measured = JointState(name=["m1"], position=array("d", [0.0]), velocity=array("d", [0.0]))
    truth = JointState(
        name=["m1", "m2"], position=array("d", [0.0, 0.0]), velocity=array("d", [0.0, 0.0]),
        effort=array("d", [0.0, 0.0]),
    )  # fmt: skip
    effort = JointState(name=["m1"], effort=array("d", [0.0]))

    def measured_fill(t: int) -> Any:
        set_stamp(measured.header.stamp, t)
        measured.position[0] = measured.velocity[0] = 0.0
        return measured

    def truth_fill(t: int) -> Any:
        set_stamp(truth.header.stamp, t)
        truth.position[0] = truth.velocity[0] = truth.position[1] = truth.velocity[1] = 0.0
        truth.effort[0] = 0.0
        return truth

    def effort_fill(t: int) -> Any:
        set_stamp(effort.header.stamp, t)
        effort.effort[0] = 0.0
        return effort

    def reference() -> Callable[[int], Any]:
        point = JointTrajectoryPoint(
            positions=array("d", [0.0]), velocities=array("d", [0.0]),
            accelerations=array("d", [0.0]),
        )  # fmt: skip
        msg = JointTrajectory(joint_names=["m1"], points=[point])

        def fill(t: int) -> Any:
            set_stamp(msg.header.stamp, t)
            point.positions[0] = point.velocities[0] = point.accelerations[0] = 0.0
            return msg

        return fill

    clock = Clock()

    def clock_fill(t: int) -> Any:
        set_stamp(clock.clock, t)
        return clock

    def stamp(m: Any) -> int:
        return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec

    return _Fill(
        clock=clock_fill,
        measured=measured_fill,
        truth=truth_fill,
        effort=effort_fill,
        raw=reference(),
        shaped=reference(),
        stamp=stamp,
        clock_stamp=lambda m: m.clock.sec * 1_000_000_000 + m.clock.nanosec,
    )


def _raw_messages() -> _Fill:
    """The same messages as CDR bytes from the package's fixed layouts (what ours sends).

    Each is packed as the nodes pack theirs: a packer of its own, bound once.
    """
    from shaped_control.bag.cdr import leading_stamp_ns
    from shaped_control.nodes import messages

    clock, measured, truth = (
        layout.packer()
        for layout in (messages.CLOCK_LAYOUT, messages.MEASURED_LAYOUT, messages.TRUTH_LAYOUT)
    )
    effort = messages.EFFORT_LAYOUT.packer()
    raw, shaped = messages.REFERENCE_LAYOUT.packer(), messages.REFERENCE_LAYOUT.packer()
    return _Fill(
        clock=clock,
        measured=lambda t: measured(t, (0.0, 0.0)),
        truth=lambda t: truth(t, (0.0,) * 6),
        effort=lambda t: effort(t, (0.0,)),
        raw=lambda t: raw(t, (0.0, 0.0, 0.0)),
        shaped=lambda t: shaped(t, (0.0, 0.0, 0.0)),
        stamp=leading_stamp_ns,
        clock_stamp=leading_stamp_ns,
    )


def _ring(steps: int, record: bool, sim_time: bool, raw: bool, spun: bool) -> dict[str, float]:
    """The ring over ``steps`` steps; ``spun``: spun as the graph spins, else by spin_once."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from shaped_control import wire
    from shaped_control.bag import schemas
    from shaped_control.nodes.messages import raw_publish
    from shaped_control.nodes.qos import CHAIN_QOS, RAW_HISTORY_QOS
    from shaped_control.nodes.spin import SPIN_TIMEOUT_S

    context = rclpy.Context()
    rclpy.init(context=context)
    overrides = [Parameter("use_sim_time", value=True)] if sim_time else []
    msg = schemas.message_class

    def qos(topic: str) -> object:
        """The graph's QoS: /reference/raw keeps its last samples for a late joiner."""
        return RAW_HISTORY_QOS if topic == wire.REFERENCE_RAW else CHAIN_QOS

    def node(name: str) -> Node:
        return Node(name, context=context, parameter_overrides=overrides)

    plant, trajectory, shaper, controller = (
        node(n) for n in ("plant", "trajectory", "shaper", "controller")
    )
    fill = _raw_messages() if raw else _rclpy_messages()
    publishers = {
        wire.CLOCK: plant,
        wire.MEASURED: plant,
        wire.TRUTH: plant,
        wire.REFERENCE_RAW: trajectory,
        wire.REFERENCE_SHAPED: shaper,
        wire.EFFORT: controller,
    }
    pub = {
        topic: owner.create_publisher(msg(wire.TOPIC_TYPES[topic]), topic, qos(topic))
        for topic, owner in publishers.items()
    }
    # on CDR bytes, published as the nodes publish them (rclpy's lowest layer, bound once)
    send = {topic: raw_publish(p) if raw else p.publish for topic, p in pub.items()}

    def subscribe(owner: Node, topic: str, callback: object) -> object:
        return owner.create_subscription(
            msg(wire.TOPIC_TYPES[topic]), topic, callback, qos(topic), raw=raw
        )

    step = {"k": 0, "shaped": -1, "measured": -1}

    def publish_step() -> None:
        t = step["k"] * 1_000_000
        send[wire.MEASURED](fill.measured(t))
        send[wire.TRUTH](fill.truth(t))
        send[wire.CLOCK](fill.clock(t))

    def on_clock(m: object) -> None:
        send[wire.REFERENCE_RAW](fill.raw(fill.clock_stamp(m)))

    def on_raw(m: object) -> None:
        send[wire.REFERENCE_SHAPED](fill.shaped(fill.stamp(m)))

    def answer(key: str, m: object) -> None:
        step[key] = fill.stamp(m)
        if step["shaped"] == step["measured"]:
            send[wire.EFFORT](fill.effort(step["shaped"]))

    end = Future()

    def on_effort(_: object) -> None:
        step["k"] += 1
        if step["k"] < steps:
            publish_step()
        elif not end.done():
            end.set_result(None)

    subscriptions = [
        subscribe(trajectory, wire.CLOCK, on_clock),
        subscribe(shaper, wire.REFERENCE_RAW, on_raw),
        subscribe(controller, wire.REFERENCE_SHAPED, lambda m: answer("shaped", m)),
        subscribe(controller, wire.MEASURED, lambda m: answer("measured", m)),
        subscribe(plant, wire.EFFORT, on_effort),
    ]
    nodes = [plant, trajectory, shaper, controller]
    folder = tempfile.mkdtemp(prefix="bench-ring-")
    stream = None
    if record:
        from mcap.writer import Writer

        recorder = Node("recorder", context=context)
        nodes.append(recorder)
        stream = open(Path(folder) / "ring.mcap", "wb")  # noqa: SIM115 (closed below)
        writer = Writer(stream, chunk_size=1 << 20)
        writer.start(profile="ros2", library="bench")
        counts: dict[str, int] = {}
        for topic, type_name in wire.TOPIC_TYPES.items():
            if topic == wire.DIAGNOSTICS:
                continue
            schema = writer.register_schema(
                type_name, "ros2msg", schemas.message_definition(type_name).encode()
            )
            channel = writer.register_channel(topic, "cdr", schema)
            counts[topic] = 0

            def on_raw_message(data: bytes, channel: int = channel, topic: str = topic) -> None:
                now = time.time_ns()
                counts[topic] += 1
                writer.add_message(channel, now, data, now)

            subscriptions.append(
                recorder.create_subscription(
                    msg(type_name), topic, on_raw_message, CHAIN_QOS, raw=True
                )
            )
    executor = EventsExecutor(context=context)
    for n in nodes:
        executor.add_node(n)
    deadline = time.monotonic() + 10.0
    expected = {
        wire.CLOCK: 1,
        wire.MEASURED: 1,
        wire.REFERENCE_RAW: 1,
        wire.REFERENCE_SHAPED: 1,
        wire.EFFORT: 1,
    }
    if record:
        expected = {topic: count + 1 for topic, count in expected.items()} | {wire.TRUTH: 1}
    while time.monotonic() < deadline and any(
        publisher.get_subscription_count() < expected.get(topic, 0)
        for topic, publisher in pub.items()
    ):
        executor.spin_once(timeout_sec=0.05)
    started, cpu = time.monotonic(), time.process_time()
    publish_step()
    while step["k"] < steps and time.monotonic() - started < 600:
        if spun:  # as Graph._spin_until: in C++ until the last step, back when idle
            executor.spin_until_future_complete(end, SPIN_TIMEOUT_S)
        else:
            executor.spin_once(timeout_sec=0.1)
    wall, cpu = time.monotonic() - started, time.process_time() - cpu
    out: dict[str, float] = {
        "steps_per_s": step["k"] / wall, "steps": step["k"], "cpu_us_per_step": cpu / steps * 1e6
    }  # fmt: skip
    if record:
        drain = time.monotonic() + 5.0  # until every message of the last step is written
        while time.monotonic() < drain and min(counts[t] for t in LOOP_TOPICS) < steps:
            executor.spin_once(timeout_sec=0.01)
        writer.finish()
        stream.close()
        out["recorded_min_per_topic"] = min(counts[t] for t in LOOP_TOPICS)
    executor.shutdown()
    for n in nodes:
        n.destroy_node()
    rclpy.shutdown(context=context)
    shutil.rmtree(folder, ignore_errors=True)  # the ring's bag is measured, not kept
    return out


def main(argv: list[str]) -> None:
    """Child process: ``ours|ring STEPS [record] [sim_time] [raw] [spun] [gc_off]``; its JSON.

    ``profile STEPS [record]``: the graph under cProfile, its per-step table (see _profile).
    """
    side, steps, flags = argv[0], int(argv[1]), set(argv[2:])
    if side == "profile":
        print(_profile(steps, "record" in flags))
        return
    if side == "ours":
        result = _ours(steps, "record" in flags, "gc_off" in flags)
    else:
        result = _ring(steps, *(flag in flags for flag in ("record", "sim_time", "raw", "spun")))
    print(json.dumps(result))


if __name__ == "__main__":
    main(sys.argv[1:])
