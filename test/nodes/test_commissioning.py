"""The commissioning excitation over the ROS 2 graph, recorded, then identified from its bag.

Lockstep: the bag's identification equals the offline run's, and the accelerometer's
messages (decoded by rosbags from the bag's own schema) are the tool's acceleration in
the run's states. Realtime: a short run on wall-clock timers is recorded with its
accelerometer and identified from the bag alone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from node_helpers import WAIT_S, stop_when
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from shaped_control import wire
from shaped_control.bag.identification import load_identification
from shaped_control.config import resolve_run
from shaped_control.core.identify import IdentificationSignals, identify
from shaped_control.core.imu import tool_acceleration
from shaped_control.core.simulation import simulate
from shaped_control.nodes.graph import Graph

CONFIG = Path(__file__).resolve().parents[2] / "config"
#: The commissioning moves with shorter waits (the graph runs about 1,000 steps/s).
SHORT = {
    "trajectory": {"start_delay_s": 0.2, "wait_s": 2.5, "hold_s": 2.5},
    "plant": {"duration_s": 5.4, "imu_noise_m_s2": 0.05},
}


def record(tmp_path: Path, values: dict) -> tuple[Path, object]:
    recorder = {"output_dir": str(tmp_path), "run_name": "excitation"}
    quiet = ["--ros-args", "--log-level", "warn"]
    with Graph(CONFIG / "commissioning.yaml", values=values, args=quiet, recorder=recorder) as g:
        result = g.run(wall_timeout_s=WAIT_S)
    assert result.finished
    return tmp_path / "excitation", result


def imu_messages(bag: Path) -> tuple[np.ndarray, np.ndarray, str]:
    """Stamps (ns), x accelerations and frame of /plant/imu, read by rosbags."""
    stamps, values, frames = [], [], set()
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        connections = [c for c in reader.connections if c.topic == wire.IMU]
        assert connections and connections[0].msgtype == "sensor_msgs/msg/Imu"
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            stamps.append(msg.header.stamp.sec * wire.NS_PER_S + msg.header.stamp.nanosec)
            values.append(msg.linear_acceleration.x)
            frames.add(msg.header.frame_id)
            assert msg.linear_acceleration.z == pytest.approx(9.80665)
            assert msg.orientation_covariance[0] == -1.0
    (frame,) = frames
    return np.array(stamps), np.array(values), frame


@pytest.mark.slow
def test_lockstep_excitation_is_recorded_and_identified_as_offline(tmp_path, capfd):
    bag, live = record(tmp_path, SHORT)
    stamps, accel, frame = imu_messages(bag)
    assert frame == wire.M2 and len(stamps) == len(live.t_s)  # one reading per step
    exact = tool_acceleration(resolve_run([CONFIG / "commissioning.yaml"], values=SHORT)
                              .scenario.plant, live.state)  # fmt: skip
    noise = accel - exact
    assert 0.03 < np.std(noise) < 0.07  # imu_noise_m_s2 = 0.05
    signals, _ = load_identification(bag)
    from_bag = identify(signals)
    config = resolve_run([CONFIG / "commissioning.yaml"], values=SHORT)
    offline = identify(
        IdentificationSignals.of_simulation(simulate(config.scenario), config.scenario)
    )
    assert len(from_bag.modes) == len(offline.modes) == 2
    for a, b in zip(from_bag.modes, offline.modes, strict=True):
        assert a.kind == b.kind
        assert a.wn_rad_s == pytest.approx(b.wn_rad_s, rel=1e-6)
        assert a.zeta == pytest.approx(b.zeta, rel=1e-5)
    (mode,) = from_bag.structural
    assert mode.wn_rad_s == pytest.approx(10.1004, rel=0.01)
    assert set(mode.seen_in) == {"effort", "x1", "imu"}


@pytest.mark.slow
# a realtime run: what it records depends on the machine's timing (late ticks integrate
# several periods); under a loaded CI run it once gave a bag too poor to find the mode in
@pytest.mark.flaky(reruns=2)
def test_realtime_excitation_is_recorded_and_identified(tmp_path, capfd):
    values = {
        "/**": {"mode": "realtime", "control_period_s": 0.005},
        "trajectory": {"start_delay_s": 0.2, "wait_s": 2.0, "hold_s": 2.0},
        "plant": {"duration_s": 0.0},
    }
    recorder = {"output_dir": str(tmp_path), "run_name": "realtime"}
    quiet = ["--ros-args", "--log-level", "error"]
    with Graph(CONFIG / "commissioning.yaml", values=values, args=quiet, recorder=recorder) as g:
        # 4.6 s of plant time (920 periods) from the recording's first message (realtime
        # nodes tick from their start, the bag from discovery on), counted in periods
        # however late a loaded machine's ticks come
        first: list[int] = []

        def recorded_enough() -> bool:
            if not first and any(g.recorder.counts.values()):
                first.append(g.plant.step_index)
            return bool(first) and g.plant.step_index >= first[0] + 920

        stop = stop_when(recorded_enough)
        g.run(stop=stop, wall_timeout_s=WAIT_S)
        stop.set()
    stamps, accel, _ = imu_messages(tmp_path / "realtime")
    assert np.ptp(accel) > 1.0  # the tool rings after the moves
    # one IMU sample a tick: 920 on an idle machine, fewer when late ticks integrate
    # several periods (each sample is stamped when it was taken: wall-clock, in order)
    assert len(stamps) > 100 and np.all(np.diff(stamps) > 0)
    signals, _ = load_identification(tmp_path / "realtime")
    assert np.allclose(np.diff(signals.t_s), 0.005)  # put on the control period's grid
    result = identify(signals)
    mode = max(result.structural, key=lambda m: m.detections["effort"].detectability)
    assert mode.wn_rad_s == pytest.approx(10.1, rel=0.03)
