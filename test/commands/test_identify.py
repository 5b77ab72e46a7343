"""``shaped-control identify`` on bags: the table, JSON, the figure and one-line refusals.

The bags are written here from offline runs of the commissioning scenario (equal to the
lockstep graph), as the recorder writes them: the topics a machine has, the accelerometer,
and the run information; the graph's own bags are identified in test/nodes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_control import wire
from shaped_control.bag.analysis import run_info_record
from shaped_control.bag.writer import BagWriter
from shaped_control.cli import main
from shaped_control.config import cli_override, resolve_run
from shaped_control.core.identify import IdentificationSignals
from shaped_control.core.modes import closed_loop_modes
from shaped_control.core.simulation import simulate

pytestmark = pytest.mark.slow  # seconds each: recorded excitations identified

CONFIG = Path(__file__).resolve().parents[2] / "config"


def assert_refused(argv: list[str], why: str) -> None:
    """``shaped-control ARGV`` as a process: exit 2, one ``error:`` line saying ``why``."""
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 2, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and why in lines[0], done.stderr
    assert "Traceback" not in done.stderr


def write_run_bag(bag: Path, values: dict | None = None, imu: bool = True) -> None:
    """A bag of the commissioning scenario run offline: shaped reference, measured, effort."""
    config = resolve_run([CONFIG / "commissioning.yaml"], values=values)
    scenario = config.scenario
    result = simulate(scenario)
    signals = IdentificationSignals.of_simulation(result, scenario)
    with BagWriter(bag) as writer:
        for topic in (wire.REFERENCE_SHAPED, wire.MEASURED, wire.EFFORT) + ((wire.IMU,) * imu):
            writer.add_topic(topic, wire.TOPIC_TYPES[topic])
        writer.add_metadata(wire.RUN_INFO, run_info_record(config.values))
        for k, t in enumerate(result.t_s):
            ns = round(t * wire.NS_PER_S)
            sec, nanosec = divmod(ns, wire.NS_PER_S)
            ref = JointTrajectory(joint_names=[wire.M1])
            ref.header.stamp.sec, ref.header.stamp.nanosec = sec, nanosec
            ref.points = [
                JointTrajectoryPoint(
                    positions=[result.shaped[k, 0]],
                    velocities=[result.shaped[k, 1]],
                    accelerations=[result.shaped[k, 2]],
                    effort=[0.0],
                )
            ]
            measured = JointState(
                name=[wire.M1],
                position=[result.measured[k, 0]],
                velocity=[result.measured[k, 1]],
                effort=[0.0],
            )
            effort = JointState(
                name=[wire.M1], position=[0.0], velocity=[0.0], effort=[result.effort_n[k]]
            )
            for msg in (measured, effort):
                msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            writer.write(wire.REFERENCE_SHAPED, serialize_message(ref), ns, ns)
            writer.write(wire.MEASURED, serialize_message(measured), ns, ns)
            writer.write(wire.EFFORT, serialize_message(effort), ns, ns)
            if imu:
                reading = Imu()
                reading.header.stamp.sec, reading.header.stamp.nanosec = sec, nanosec
                reading.header.frame_id = wire.M2
                reading.linear_acceleration.x = float(signals.imu[k])
                writer.write(wire.IMU, serialize_message(reading), ns, ns)


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("identify") / "commissioning_bag"
    write_run_bag(path)
    return path


def test_json_names_the_modes_their_kind_and_the_signals_that_saw_them(bag, tmp_path, capsys):
    code = main(["identify", str(bag), "--json", "--plots", str(tmp_path)])
    out = capsys.readouterr()
    assert code == 0, out.err
    result = json.loads(out.out)[str(bag)]
    (structural,) = result["structural"]
    assert structural["wn_rad_s"] == pytest.approx(10.1004, rel=0.01)  # the closed loop's
    assert structural["zeta"] == pytest.approx(0.0604, rel=0.15)
    assert set(structural["seen_in"]) == {"effort", "x1", "imu"}
    assert structural["wn_std_rad_s"] >= 0 and structural["zeta_std"] >= 0
    kinds = sorted(m["kind"] for m in result["modes"])
    assert kinds == ["loop", "structural"]
    png = tmp_path / "commissioning_identify.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "identifying" in out.err  # progress on stderr


def test_table_and_statements(bag, capsys):
    code = main(["identify", str(bag), "--no-plots", "--signals", "effort,x1"])
    out = capsys.readouterr().out
    assert code == 0
    assert "structural" in out and "loop" in out
    assert "seen in effort, x1" in out and "imu" not in out


def test_imu_alone_sees_the_mode_but_cannot_classify_it(bag, capsys):
    code = main(["identify", str(bag), "--no-plots", "--signals", "imu", "--json"])
    modes = json.loads(capsys.readouterr().out)[str(bag)]["modes"]
    assert code == 0
    tool = max(modes, key=lambda m: m["signals"]["imu"]["detectability"])
    assert tool["wn_rad_s"] == pytest.approx(10.1004, rel=0.01)
    assert tool["kind"] == "unclassified"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--signals", "effort,speed"], "speed is not a signal"),
        (["--max-wn", "-3"], "--max-wn"),
        (["--joint", "m1"], "--joint needs --excitation-end S"),
        (["--excitation-end", "2"], "--excitation-end goes with --joint NAME"),
        (["--joint", "m1", "--excitation-end", "nan"], "--excitation-end=nan is not finite"),
        (["--joint", "m1", "--excitation-end", "2", "--umax", "0"], "--umax"),
        (["--joint", "m1", "--excitation-end", "2", "--signals", "imu"], "effort and position"),
    ],
)
def test_bad_options_are_one_line_errors(bag, capsys, argv, message):
    code = main(["identify", str(bag), "--no-plots", *argv])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_a_bag_without_the_joint_state_topic_is_named(bag, capsys):
    code = main(["identify", str(bag), "--no-plots", "--joint", "m1", "--excitation-end", "2"])
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 2 and last.startswith("error: bag ") and "topic=/joint_states is not in" in last


def test_too_short_and_imu_less_bags_are_refused_with_why(tmp_path):
    short = tmp_path / "short_bag"
    write_run_bag(
        short,
        {"trajectory": {"wait_s": 0.4, "hold_s": 0.4}, "plant": {"duration_s": 1.5}},
        imu=False,
    )
    for argv, why in (
        ([str(short)], "too short for identification"),
        ([str(short), "--signals", "imu"], "has no /plant/imu"),
        ([str(tmp_path / "nowhere")], "nowhere"),
    ):
        assert_refused(["identify", "--no-plots", *argv], why)


def commission_json(tmp_path: Path, capsys, argv: list[str]) -> tuple[dict, Path]:
    """``commission --offline ... --json``: its summary and its run folder."""
    code = main(["commission", "--offline", *argv, "--out", str(tmp_path), "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    (folder,) = tmp_path.iterdir()
    return json.loads(out.out), folder


MISTUNED = ["plant.k2_n_m=5", "plant.m2_kg=0.15"]  # k2 x 0.5, m2 x 1.5


@pytest.mark.parametrize("plant", MISTUNED)
def test_commission_removes_90_percent_on_a_mistuned_machine_smc(tmp_path, capsys, plant):
    summary, folder = commission_json(tmp_path, capsys, ["--params-file", "commissioning_smc",
                                                          "-p", plant])  # fmt: skip
    rows = summary["verification"]
    assert list(rows) == ["unshaped", "nominal", "commissioned"]  # no loop mode: no multi-mode
    assert summary["loop_modes"] == [] and summary["multimode"] is None
    assert rows["commissioned"]["removed_fraction"] >= 0.9  # of the unshaped, one window
    # the same design for the nominal mode leaves more
    assert rows["commissioned"]["residual_vibration_m"] < rows["nominal"]["residual_vibration_m"]
    assert len({tuple(r["window_s"]) for r in rows.values()}) == 1
    commissioned = resolve_run([CONFIG / "smc_unshaped.yaml", folder / "commissioned_shaper.yaml"])
    assert commissioned.values["shaper"]["type"] == summary["recommended"]["params"]["type"]
    assert commissioned.values["shaper"]["wn_rad_s"] == pytest.approx(
        summary["recommended"]["params"]["wn_rad_s"]
    )
    assert commissioned.values["shaper"]["extra_modes_wn_rad_s"] == ()
    assert {p.name for p in folder.iterdir()} >= {
        "report.md", "identify.png", "comparison.png", "summary.json", "identification.json"
    }  # fmt: skip
    report = (folder / "report.md").read_text()
    assert "removed" in report and "No loop mode identified" in report


@pytest.mark.parametrize("plant", MISTUNED)
def test_commission_shapes_the_pid_loop_mode_too(tmp_path, capsys, plant):
    summary, folder = commission_json(tmp_path, capsys, ["-p", plant])
    rows = summary["verification"]
    assert list(rows) == ["unshaped", "nominal", "structural_only", "commissioned"]
    assert len({tuple(r["window_s"]) for r in rows.values()}) == 1  # one window for all four
    # the target, in the window all four share (it opens after the longest shaper)
    assert rows["commissioned"]["removed_fraction"] >= 0.9
    residual = {name: row["residual_vibration_m"] for name, row in rows.items()}
    assert residual["commissioned"] < residual["structural_only"] < residual["nominal"]
    # the extra mode is the loop's own pair of this machine (core.modes, discrete loop)
    config = resolve_run([CONFIG / "commissioning.yaml"], [cli_override(plant)])
    (loop,) = [m for m in closed_loop_modes(config.scenario) if m.kind == "loop"]
    shaper = summary["commissioned"]
    assert shaper["extra_modes_wn_rad_s"] == [pytest.approx(loop.wn_rad_s, rel=0.01)]
    assert shaper["extra_modes_zeta"] == [pytest.approx(loop.zeta, rel=0.15)]
    assert {m["kind"] for m in summary["multimode"]["modes"]} == {"structural", "loop"}
    assert all(m["worst_vibration"] <= 0.05 for m in summary["multimode"]["modes"])
    assert "ei" in summary["multimode"]["types_set_apart"]  # EI takes zeta up to 0.3 only
    # its cost: the multi-mode shaper is longer, so the shared window opens later
    delay = {name: row["shaper_delay_s"] for name, row in rows.items()}
    assert delay["commissioned"] > delay["structural_only"] + 0.3
    without = summary["without_multimode"]
    assert without["unshaped"]["window_s"][0] < rows["unshaped"]["window_s"][0]
    assert without["structural_only"]["removed_fraction"] < 0.9  # there the loop mode rings
    written = resolve_run([CONFIG / "commissioning.yaml", folder / "commissioned_shaper.yaml"])
    assert written.values["shaper"]["extra_modes_zeta"] == pytest.approx(
        tuple(shaper["extra_modes_zeta"])
    )
    assert written.scenario.shaper.duration_s == pytest.approx(delay["commissioned"], abs=2e-3)
    report = (folder / "report.md").read_text()
    assert "Multi-mode shaper" in report and "later" in report and "structural_only" in report


def test_commission_says_when_there_is_nothing_to_shape(tmp_path, capsys):
    argv = ["commission", "--offline", "-p", "plant.m2_kg=0.001", "-p", "plant.k2_n_m=1000"]
    code = main([*argv, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "nothing to commission: " in err and "no structural mode" in err


def test_commission_refuses_bad_input_before_anything_runs(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    out = tmp_path / "runs"
    for argv, why in (
        (["--tolerance", "0", "--out", str(out)], "--tolerance"),
        (["-p", "plant.k2_n_m=-1", "--out", str(out)], "k2_n_m"),
        (["--out", str(blocker / "runs")], "is a file"),
    ):
        assert_refused(["commission", "--offline", *argv], why)
    assert not out.exists()  # no run folder for a chain that never started


def write_joint_states_bag(bag: Path, gap_s: tuple[float, float] | None = None) -> float:
    """/joint_states as a broadcaster at an uneven 100 Hz publishes it, and a tip Imu (y).

    The run: the SMC commissioning scenario offline (1 kHz); each message carries the loop's
    sample it was taken at, 10 +- 4 ms after the last (``gap_s``: none in that span).
    Returns the closed loop's structural frequency (rad/s), by core.modes.
    """
    scenario = resolve_run([CONFIG / "commissioning_smc.yaml"]).scenario
    result = simulate(scenario)
    accel = IdentificationSignals.of_simulation(result, scenario).imu
    rng = np.random.default_rng(3)
    picks = np.arange(0, result.t_s.size - 5, 10) + rng.integers(
        -4, 5, (result.t_s.size - 5) // 10 + 1
    )
    picks = np.unique(np.clip(picks, 0, result.t_s.size - 1))
    if gap_s is not None:
        picks = picks[(result.t_s[picks] < gap_s[0]) | (result.t_s[picks] > gap_s[1])]
    with BagWriter(bag) as writer:
        writer.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        writer.add_topic("/tip/imu", "sensor_msgs/msg/Imu")
        for k in picks:
            ns = round(result.t_s[k] * wire.NS_PER_S)
            state = JointState(
                name=["m1"],
                position=[result.measured[k, 0]],
                velocity=[result.measured[k, 1]],
                effort=[result.effort_n[k]],
            )
            reading = Imu()
            reading.linear_acceleration.y = float(accel[k])
            for msg in (state, reading):
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, wire.NS_PER_S)
            writer.write("/joint_states", serialize_message(state), ns, ns)
            writer.write("/tip/imu", serialize_message(reading), ns, ns)
    (mode,) = [m for m in closed_loop_modes(scenario) if m.kind == "structural"]
    return mode.wn_rad_s


JOINT = ["--joint", "m1", "--excitation-end", "4.8", "--no-plots"]


def test_jittered_joint_states_are_resampled_and_the_imu_read(tmp_path, capsys):
    bag = tmp_path / "jittered"
    wn = write_joint_states_bag(bag)
    argv = ["identify", str(bag), *JOINT, "--imu-topic", "/tip/imu", "--imu-axis", "y"]
    assert main([*argv, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)[str(bag)]
    (note,) = result["notes"]
    assert note.startswith("joint m1's stamps are jittered (periods 2.") and "resampled" in note
    mode = min(result["structural"], key=lambda m: abs(m["wn_rad_s"] - wn))
    assert mode["wn_rad_s"] == pytest.approx(wn, rel=0.01)
    assert {"effort", "imu"} <= set(mode["seen_in"])
    assert main(argv) == 0
    assert "stamps are jittered" in capsys.readouterr().out  # the text report says it too


def test_an_imu_topic_of_another_type_is_refused_naming_both_types(tmp_path, capsys):
    """A JointState topic given as --imu-topic: both types named, not 'not CDR'."""
    bag = tmp_path / "states"
    write_joint_states_bag(bag)
    assert main(["identify", str(bag), *JOINT, "--imu-topic", "/joint_states"]) == 2
    (line,) = [x for x in capsys.readouterr().err.splitlines() if x.startswith("error:")]
    assert "sensor_msgs/msg/JointState" in line and "sensor_msgs/msg/Imu" in line, line


def test_a_gap_in_the_joint_states_is_refused_naming_the_bound(tmp_path, capsys):
    bag = tmp_path / "gap"
    write_joint_states_bag(bag, gap_s=(6.0, 6.2))
    assert main(["identify", str(bag), *JOINT]) == 2
    (line,) = [x for x in capsys.readouterr().err.splitlines() if x.startswith("error:")]
    assert "joint='m1': a gap of 0.2" in line and "max_gap_periods=5 periods" in line
