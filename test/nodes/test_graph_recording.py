"""A real lockstep run of the graph, recorded: the bag is the run, read back independently.

One recorded SMC+ZVD run serves four checks: rosbags decodes every message from the bag's
own schemas and the values are the run's; the counts are the steps; the analysis of the
bag equals the live metrics of the run; a replay of the bag's reference drives a new
controller and plant in realtime mode.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import rclpy
from node_helpers import SHORT_TRAJECTORY, WAIT_S
from rclpy.context import Context
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from shaped_control.bag.analysis import load_run
from shaped_control.bag.reader import TruncatedBagWarning, open_bag
from shaped_control.cli import main as cli_main
from shaped_control.core.metrics import compute_metrics
from shaped_control.nodes.controller import ControllerNode
from shaped_control.nodes.graph import Graph, GraphResult
from shaped_control.nodes.params import values_as_overrides
from shaped_control.nodes.plant import PlantNode
from shaped_control.nodes.spin import make_executor

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CONFIG = Path(__file__).resolve().parents[2] / "config"
TRAJECTORY = {**SHORT_TRAJECTORY, "amplitude_m": 0.5, "wait_s": 1.5}
LOOP_TOPICS = ("/clock", "/reference/raw", "/reference/shaped", "/plant/measured")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[GraphResult, Path]:
    folder = tmp_path_factory.mktemp("recorded")
    values = {"trajectory": TRAJECTORY, "plant": {"duration_s": 4.0}}
    with Graph(
        CONFIG / "smc_zvd.yaml",
        values=values,
        recorder={"output_dir": str(folder), "run_name": "bag"},
    ) as graph:
        result = graph.run(wall_timeout_s=WAIT_S)
    assert result.finished
    return result, folder / "bag"


def test_rosbags_decodes_the_run_from_the_bags_own_schemas(recorded):
    result, bag = recorded
    steps = len(result.t_s)
    assert steps == 4000
    truth, effort, counts = [], [], {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for connection, _, data in reader.messages():
            message = reader.deserialize(data, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.topic == "/plant/truth":
                truth.append((message.position[0], message.position[1], message.velocity[0]))
            elif connection.topic == "/plant/effort":
                effort.append(message.effort[0])
    for topic in LOOP_TOPICS:
        # the plant also published the state after the last step, and the chain answered it
        assert counts[topic] in (steps, steps + 1), (topic, counts)
    assert counts["/plant/truth"] == steps
    truth = np.array(truth)
    np.testing.assert_array_equal(truth[:, 0], result.x1)
    np.testing.assert_array_equal(truth[:, 1], result.x2)
    np.testing.assert_array_equal(truth[:, 2], result.state[:, 1])
    np.testing.assert_array_equal(np.array(effort[:steps]), result.effort_n)


def test_bag_analysis_equals_the_live_metrics(recorded, capsys):
    result, bag = recorded
    live = compute_metrics(result.signals())
    from_bag = load_run(bag)
    assert not from_bag.truncated
    assert from_bag.run_info["params"]["controller"]["type"] == "smc"
    assert compute_metrics(from_bag.signals) == live
    assert cli_main(["analyze", str(bag), "--json", "--no-plots"]) == 0
    assert json.loads(capsys.readouterr().out)[str(bag)] == live.to_dict()


def test_a_replayed_reference_drives_a_new_controller_and_plant_in_realtime(recorded, tmp_path):
    """Replay /clock and /reference/shaped; realtime nodes on sim time, with another lambda."""
    _, bag = recorded
    context = Context()
    rclpy.init(context=context)
    # 200 Hz on the replayed sim time; lambda * dt = 0.5 keeps the discrete SMC stable
    common = {"mode": "realtime", "control_period_s": 0.005, "use_sim_time": True}
    controller = ControllerNode(
        context=context,
        parameter_overrides=values_as_overrides({**common, "type": "smc", "smc_lambda": 100.0}),
    )
    plant = PlantNode(
        context=context, parameter_overrides=values_as_overrides(common), record_history=True
    )
    executor = make_executor(context)
    for node in (controller, plant):
        executor.add_node(node)
    # at half speed: sim time (the bag's own /clock) leaves a loaded 2-core machine room
    replay = subprocess.Popen(
        [sys.executable, "-m", "shaped_control", "replay", str(bag), "--topics", "/clock",
         "/reference/shaped", "--rate", "0.5", "--wait-for-subscribers", "120"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + WAIT_S
        while replay.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        output = replay.communicate(timeout=WAIT_S)[0]
    finally:
        if replay.poll() is None:
            replay.kill()
        executor.shutdown()
        controller.destroy_node()
        plant.destroy_node()
        rclpy.try_shutdown(context=context)
    assert replay.returncode == 0, output
    assert "replayed" in output
    history = np.array(plant.history)
    t_s, x1 = history[:, 0] / 1e9, history[:, 1]
    # the plant stepped on the replayed sim time: 700 ticks of 5 ms idle, fewer where a
    # loaded machine made late ticks (each integrates the periods it missed)
    assert len(history) > 100
    shaped = load_run(bag).signals
    reference = np.interp(t_s, shaped.t_s, shaped.shaped_pos)
    # m1 follows the replayed reference all along (realtime: latest values, late ticks)
    moving = t_s > 0.2
    error = np.abs(x1[moving] - reference[moving]).max()
    assert error < 0.15, f"m1 strays {error:.3f} m from the replayed reference"
    # at the target: the window ends before the return (2.1 s) with room for late ticks
    assert np.abs(x1[(t_s > 1.3) & (t_s < 2.0)] - 0.5).max() < 0.1
    assert np.abs(history[:, 5]).max() <= 75.0


def test_a_recorder_killed_mid_run_leaves_a_bag_that_is_still_analysed(tmp_path, capsys):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    graph = subprocess.Popen(
        [sys.executable, "-m", "shaped_control.nodes.graph", "--record", str(tmp_path), "--ros-args",
         "--params-file", str(CONFIG / "pid_zv.yaml"), "-p", "plant:duration_s:=600.0"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
    )  # fmt: skip
    try:
        bag = _wait_for_recorded_time(tmp_path, sim_s=5.5, timeout_s=WAIT_S)
    finally:
        graph.send_signal(signal.SIGKILL)
        graph.wait(timeout=10)
    code = cli_main(["analyze", str(bag), "--json", "--no-plots"])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "was never finished" in out.err
    metrics = json.loads(out.out)[str(bag)]
    assert metrics["m2"]["residual_vibration"] > 0.0
    assert metrics["effort"]["peak"] <= 75.0


def _wait_for_recorded_time(folder: Path, sim_s: float, timeout_s: float) -> Path:
    """Poll the growing bag until its truth has passed ``sim_s``; return the bag folder."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        time.sleep(0.5)
        bags = [p for p in folder.iterdir() if p.is_dir()]
        if not bags:
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", TruncatedBagWarning)
                reader = open_bag(bags[0])
                last = max(
                    (m.publish_time_ns for m in reader.messages(["/plant/truth"])), default=0
                )
        except Exception:  # a file in the making: try again
            continue
        if last / 1e9 > sim_s:
            return bags[0]
    raise AssertionError(f"the graph did not record {sim_s} s of sim time in {timeout_s} s")
