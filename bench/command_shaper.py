"""The command shaper: a 6-joint trajectory shaped whole, and 6 joints streamed at 1 kHz.

Trajectory: a JointTrajectory of N points (6 joints, positions and velocities, a point
every 10 ms) through the node's own path without DDS: its CDR bytes (what the node's raw
subscription gets) read, checked, sampled as the JointTrajectoryController interpolates
it, convolved joint by joint with zvd shapers, and the shaped JointTrajectory's bytes
written (a point every 10 ms). The reference
is a plain numpy convolution of the same trajectory: the positions interpolated linearly
on the same grid (``np.interp``) and convolved with each joint's impulses as a dense
kernel (``np.convolve``), no checks and no message. The quantity is trajectories per
second; the issue's target, within 10 ms, is 100 a second.

Streaming: the ``command_shaper`` executable (commands, 6 zvd joints, realtime, a 1 ms
sample period) fed 6 setpoints at 1 kHz by a feeder process; the reference is a bare relay
process whose 1 ms timer republishes the latest setpoint, no maths. A counting process
counts the messages on the output topic in a window after a warm-up: served = count /
(window x rate). Each run has a DDS domain of its own.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bench.harness import Comparison, Measured
from bench.realtime import count_beside

ROOT = Path(__file__).resolve().parents[1]
JOINTS = tuple(f"joint_{index}" for index in range(6))
POINT_S = 0.01
INPUT = "/command_shaper/commands"
OUTPUT = "/forward_position_controller/commands"


def _values(period_s: float) -> dict[str, object]:
    """The command shaper's parameters: 6 joints, zvd, modes from 4 to 9 rad/s."""
    values: dict[str, object] = {"joints": list(JOINTS), "sample_period_s": period_s}
    for index, joint in enumerate(JOINTS):
        values.update(
            {f"{joint}.type": "zvd", f"{joint}.wn_rad_s": 4.0 + index, f"{joint}.zeta": 0.03}
        )
    return values


def _message(points: int):
    """A 6-joint JointTrajectory of ``points`` points (positions, velocities), ending at rest."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    t = np.arange(1, points + 1) * POINT_S
    phases = np.arange(6)[None, :]
    positions = (
        np.sin(2.0 * math.pi * 0.2 * t[:, None] + phases) * np.minimum(1.0, t[-1] - t)[:, None]
    )
    velocities = np.gradient(positions, POINT_S, axis=0)
    velocities[-1] = 0.0
    message = JointTrajectory(joint_names=list(JOINTS))
    for k in range(points):
        sec, nanosec = divmod(round(t[k] * 1e9), 1_000_000_000)
        message.points.append(
            JointTrajectoryPoint(
                positions=positions[k].tolist(),
                velocities=velocities[k].tolist(),
                time_from_start=Duration(sec=sec, nanosec=nanosec),
            )
        )
    return message


def _rate(work: Callable[[], None], repeats: int) -> Measured:
    """Trajectories a second over ``repeats`` runs of ``work`` (the best; and the median)."""
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        work()
        times.append(time.perf_counter() - started)
    return 1.0 / min(times), {
        "best_ms": 1e3 * min(times),
        "median_ms": 1e3 * float(np.median(times)),
    }


def _ours(points: int, repeats: int) -> Measured:
    """The node's path: the received bytes read, checked, sampled, convolved, written."""
    from rclpy.serialization import serialize_message

    from shaped_control.core.joint_shapers import design_joint_shapers, joint_rows
    from shaped_control.core.trajectory_shaping import TrajectoryShaper
    from shaped_control.nodes.command_shaper import shape_trajectory_bytes

    values = {spec.name: spec.default for joint in JOINTS for spec in joint_rows(joint)}
    values.update(_values(POINT_S))
    shapers = design_joint_shapers(values, JOINTS, POINT_S)
    data = serialize_message(_message(points))  # what the subscription hands the node

    def work() -> None:
        shape_trajectory_bytes(TrajectoryShaper(JOINTS, shapers, POINT_S, 100_000), data, 0)

    return _rate(work, repeats)


def _numpy(points: int, repeats: int) -> Measured:
    """Plain numpy: linear interpolation on the grid and a dense convolution per joint."""
    from shaped_control.core.joint_shapers import design_joint_shapers, joint_rows

    values = {spec.name: spec.default for joint in JOINTS for spec in joint_rows(joint)}
    values.update(_values(POINT_S))
    kernels = []
    for shaper in design_joint_shapers(values, JOINTS, POINT_S):
        kernel = np.zeros(shaper.length)
        kernel[shaper.delays] = shaper.amplitudes
        kernels.append(kernel)
    message = _message(points)

    def work() -> None:
        times = np.array(
            [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in message.points]
        )
        positions = np.array([p.positions for p in message.points])
        grid = np.arange(0.0, times[-1] + POINT_S / 2, POINT_S)
        for joint, kernel in enumerate(kernels):
            np.convolve(np.interp(grid, times, positions[:, joint]), kernel)

    return _rate(work, repeats)


def _served(side: str, rate_hz: float, domain: int, warmup_s: float, window_s: float) -> float:
    """One streaming run: start ``side`` and a feeder, count the outputs; the share served."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    period = 1.0 / rate_hz
    with tempfile.TemporaryDirectory() as folder:
        params = Path(folder) / "command_shaper.yaml"
        values = {"mode": "realtime", "input": "commands", "timeout_s": 1.0, **_values(period)}
        params.write_text(yaml.safe_dump({"command_shaper": {"ros__parameters": values}}))
        if side == "ours":
            shaper = [
                str(Path(sys.executable).parent / "command_shaper"),
                "--ros-args",
                "--params-file",
                str(params),
            ]
        else:
            shaper = [sys.executable, "-m", "bench.command_shaper", "relay", str(period)]
        commands = [shaper, [sys.executable, "-m", "bench.command_shaper", "feed", str(period)]]
        counter = [sys.executable, "-m", "bench.command_shaper", "count", str(warmup_s)]
        count = count_beside(commands, [*counter, str(window_s)], env)["count"]
    return min(1.0, count / (window_s * rate_hz))


def comparisons(
    points: int, repeats: int, rate_hz: float, warmup_s: float, window_s: float
) -> list[Comparison]:
    """The trajectory against plain numpy, and the stream against a bare relay."""
    return [
        Comparison(
            name=f"command shaper, 6-joint trajectory of {points:,} points",
            unit="trajectories/s",
            ours=lambda: _ours(points, repeats),
            references={"numpy interp + convolve": lambda: _numpy(points, repeats)},
            target="within 10 ms (>= 100/s)",
            target_ratio=0.0,
            target_value=100.0,
            notes=f"best of {repeats} runs a round; ours reads the CDR bytes, checks, "
            "interpolates as the JTC, convolves and writes the shaped message's bytes",
        ),
        Comparison(
            name=f"command shaper, 6 joints streamed at {rate_hz:g} Hz",
            unit="share of periods",
            ours=lambda: _served("ours", rate_hz, 210, warmup_s, window_s),
            references={"bare relay": lambda: _served("relay", rate_hz, 211, warmup_s, window_s)},
            target=">= 0.99 of periods",
            target_ratio=0.0,
            target_value=0.99,
            notes=f"outputs counted on {OUTPUT} over {window_s:g} s after {warmup_s:g} s",
        ),
    ]


def _process(name: str):  # rclpy, imported in the child processes only
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node(name, context=context)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    return context, node, executor


def _spin(context: Any, executor: Any) -> None:
    stop = threading.Event()  # SIGINT inside a callback of the C++ executor is not raised
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    while context.ok() and not stop.is_set():
        executor.spin_once(timeout_sec=0.1)


def _feed(period_s: float) -> None:
    """Setpoints for the 6 joints every period: slow sines."""
    from std_msgs.msg import Float64MultiArray

    context, node, executor = _process("bench_feeder")
    publisher = node.create_publisher(Float64MultiArray, INPUT, 10)
    started = time.monotonic()

    def tick() -> None:
        t = time.monotonic() - started
        publisher.publish(Float64MultiArray(data=[math.sin(0.5 * t + k) for k in range(6)]))

    node.create_timer(period_s, tick)
    _spin(context, executor)


def _relay(period_s: float) -> None:
    """The reference: the latest setpoint republished every period, no maths."""
    from std_msgs.msg import Float64MultiArray

    context, node, executor = _process("bench_relay")
    publisher = node.create_publisher(Float64MultiArray, OUTPUT, 10)
    latest: list[Float64MultiArray] = []

    def keep(message: Float64MultiArray) -> None:
        latest[:] = [message]

    node.create_subscription(Float64MultiArray, INPUT, keep, 10)
    node.create_timer(period_s, lambda: latest and publisher.publish(latest[0]))
    _spin(context, executor)


def _count(warmup_s: float, window_s: float) -> None:
    from std_msgs.msg import Float64MultiArray

    _, node, executor = _process("bench_counter")
    counted = [0]
    node.create_subscription(
        Float64MultiArray, OUTPUT, lambda _: counted.__setitem__(0, counted[0] + 1), 100
    )
    deadline = time.monotonic() + 60.0
    while not counted[0] and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    for window, key in ((warmup_s, None), (window_s, "count")):
        counted[0] = 0
        end = time.monotonic() + window
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        if key:
            print(json.dumps({"count": counted[0]}))


def main(argv: list[str]) -> None:
    """Child process: ``feed PERIOD_S``, ``relay PERIOD_S`` or ``count WARMUP_S WINDOW_S``."""
    if argv[0] == "count":
        _count(float(argv[1]), float(argv[2]))
    elif argv[0] == "feed":
        _feed(float(argv[1]))
    else:
        _relay(float(argv[1]))


if __name__ == "__main__":
    main(sys.argv[1:])
