"""The standalone recorder stores the loop nodes' parameters as the bag's run information."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
import rclpy
from node_helpers import WAIT_S, NodeProcess, write_params
from rclpy.context import Context
from rclpy.parameter import Parameter

from shaped_control.bag.analysis import load_run
from shaped_control.bag.reader import open_bag
from shaped_control.core.parameters import NODES, resolve
from shaped_control.nodes.controller import ControllerNode
from shaped_control.nodes.recorder import Recorder
from shaped_control.nodes.spin import make_executor
from shaped_control.wire import RUN_INFO

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
#: The README's separate-process example, in realtime, with values that are not defaults.
SECTIONS = {
    "/**": {"mode": "realtime", "control_period_s": 0.01},
    "trajectory": {"start_delay_s": 0.2, "ramp_s": 0.5, "wait_s": 30.0},
    "shaper": {"type": "zvd", "wn_rad_s": 12.0},
    "controller": {"umax_n": 60.0, "smc_m1_bounds_kg": [3.0, 7.0]},
    "plant": {"m1_kg": 4.5},
}


def expected_params(sections: dict[str, dict[str, object]]) -> dict[str, dict[str, object]]:
    """Every node's table values, as the composed graph's run information holds them."""
    resolved = resolve({node: {"ros__parameters": values} for node, values in sections.items()})
    return json.loads(json.dumps(resolved))


def stored_run_info(bag_dir: Path) -> dict[str, object]:
    record = open_bag(bag_dir).metadata()[RUN_INFO]
    assert record["source"] == "recorder"
    return {key: json.loads(record[key]) for key in ("params", "missing_nodes")}


def wait_for_output(process: NodeProcess, text: str, count: int, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while process.output().count(text) < count:
        assert process.process.poll() is None, process.output()
        assert time.monotonic() < deadline, process.output()
        time.sleep(0.1)


def test_recorder_process_stores_every_loop_nodes_parameters(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the children run this checkout's code
    params = write_params(
        tmp_path / "realtime.yaml",
        {**SECTIONS, "recorder": {"output_dir": str(tmp_path), "run_name": "bag"}},
    )
    processes = {name: NodeProcess(name, params, tmp_path) for name in NODES}
    processes["recorder"] = NodeProcess("recorder", params, tmp_path)
    try:
        wait_for_output(processes["recorder"], "collected ", len(NODES), WAIT_S)
        time.sleep(2.0)
        codes = {name: process.stop() for name, process in reversed(processes.items())}
    finally:
        for process in processes.values():
            process.process.kill()
    recorder_log = processes["recorder"].output()
    assert codes == dict.fromkeys(processes, 0), recorder_log
    assert "Traceback" not in recorder_log and "lacks" not in recorder_log
    info = stored_run_info(tmp_path / "bag")
    assert info == {"params": expected_params(SECTIONS), "missing_nodes": []}
    params = info["params"]
    assert params["plant"]["mode"] == "realtime"
    assert params["controller"]["umax_n"] == 60.0
    assert params["controller"]["smc_m1_bounds_kg"] == [3.0, 7.0]
    assert params["shaper"]["type"] == "zvd"
    assert "use_sim_time" not in params["plant"]  # only the table's parameters
    run = load_run(tmp_path / "bag")
    assert not run.lockstep
    assert run.signals.umax_n == 60.0
    # 2 s of realtime rows: 200 ticks on an idle machine, fewer where a loaded one made
    # late ticks (each integrates the periods it missed); the run information is the point
    assert len(run.signals.t_s) > 10


def spin_until(executors, done, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        for executor in executors:
            executor.spin_once(timeout_sec=0.01)
    return done()


def test_missing_nodes_are_named_never_invented(tmp_path, capfd):
    contexts = [Context(), Context()]
    for context in contexts:
        rclpy.init(context=context)
    try:
        given = {"mode": "realtime", "umax_n": 60.0}
        controller = ControllerNode(
            context=contexts[0],
            parameter_overrides=[Parameter(name, value=value) for name, value in given.items()],
        )
        overrides = [
            Parameter("output_dir", value=str(tmp_path)),
            Parameter("run_name", value="bag"),
        ]
        recorder = Recorder(
            context=contexts[1], parameter_overrides=overrides, collect_run_info=True
        )
        executors = [make_executor(context) for context in contexts]
        executors[0].add_node(controller)
        executors[1].add_node(recorder)
        assert spin_until(executors, lambda: "controller" not in recorder.missing_nodes, WAIT_S)
        recorder.destroy_node()
        controller.destroy_node()
        for executor in executors:
            executor.shutdown()
    finally:
        for context in contexts:
            rclpy.try_shutdown(context=context)
    info = stored_run_info(tmp_path / "bag")
    expected = expected_params({"/**": {"mode": "realtime"}, "controller": {"umax_n": 60.0}})
    assert info == {
        "params": {"controller": expected["controller"]},
        "missing_nodes": ["trajectory", "shaper", "plant"],
    }
    assert "run information lacks trajectory, shaper, plant" in capfd.readouterr().err


def test_a_bag_closed_before_any_answer_says_every_node_is_missing(tmp_path):
    context = Context()
    rclpy.init(context=context)
    try:
        overrides = [Parameter("output_dir", value=str(tmp_path)), Parameter("run_name", value="b")]
        Recorder(context=context, parameter_overrides=overrides, collect_run_info=True).close()
    finally:
        rclpy.try_shutdown(context=context)
    assert stored_run_info(tmp_path / "b") == {"params": {}, "missing_nodes": list(NODES)}


def test_the_composed_graphs_recorder_collects_nothing(tmp_path):
    context = Context()
    rclpy.init(context=context)
    try:
        overrides = [Parameter("output_dir", value=str(tmp_path)), Parameter("run_name", value="b")]
        Recorder(context=context, parameter_overrides=overrides).close()
    finally:
        rclpy.try_shutdown(context=context)
    assert RUN_INFO not in open_bag(tmp_path / "b").metadata()
