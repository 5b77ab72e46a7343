"""`shaped-control paper` over the ROS 2 graph: a reduced matrix, recorded and reported.

The "shaped" group (PID + ZV and SMC + ZVD) on a short trajectory runs through the
composed graph in lockstep, each run recorded; the report's numbers are then held to the
bags (read by the project's reader and, independently, by rosbags) and to the offline
simulator.
"""

import json

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from shaped_control.bag.analysis import load_run
from shaped_control.cli import main
from shaped_control.core.metrics import compare_metrics

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SHORT = [
    "trajectory.start_delay_s=0.1", "trajectory.ramp_s=0.3", "trajectory.wait_s=0.8",
    "trajectory.return_s=0.3", "trajectory.hold_s=0.1", "plant.duration_s=1.8",
]  # fmt: skip
RUNS = ("pid_zv", "smc_zvd")


def test_a_reduced_matrix_over_the_graph_is_recorded_and_reported(tmp_path, capfd):
    argv = ["paper", "--group", "shaped", "--out", str(tmp_path)]
    for text in SHORT:
        argv += ["-p", text]
    assert main(argv) == 0
    out, err = capfd.readouterr()
    (folder,) = tmp_path.iterdir()
    assert folder.name.endswith("-paper-claims")
    assert "[1/2] pid_zv: running ..." in err and "[2/2] smc_zvd: running ..." in err
    assert "smc_beats_pid" in out and "graph vs offline simulator: largest difference" in out
    data = json.loads((folder / "report.json").read_text())
    assert data["engine"].startswith("ROS 2 node graph")
    assert data["graph_vs_offline_max_abs_diff"] < 1e-9
    assert [c["key"] for c in data["claims"]] == ["smc_beats_pid"]
    assert "conclusion" in data["claims_left_out"]
    # the report's metrics are those of the recorded bags, compared in one window
    bags = {name: folder / name / f"{name}_bag" for name in RUNS}
    signals = {name: load_run(bag).signals for name, bag in bags.items()}
    expected = {n: m.to_dict() for n, m in compare_metrics(signals).items()}
    assert data["groups"]["shaped"] == json.loads(json.dumps(expected))
    for name, bag in bags.items():
        assert data["runs"][name]["steps"] == 1800
        truth = []
        with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
            for connection, _, raw in reader.messages():
                if connection.topic == "/plant/truth":
                    truth.append(reader.deserialize(raw, connection.msgtype).position[1])
        np.testing.assert_array_equal(np.array(truth), signals[name].x2)
        assert signals[name].command_n is not None
    report = (folder / "report.md").read_text()
    assert "**holds only against the shaped reference**" in report or "**holds**" in report
    assert "![Figs. 7-8" in report and (folder / "fig7-8_shaped.png").stat().st_size > 20_000
