"""Analysis from a bag alone equals the metrics of the run that was written into it."""

import json

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_control.bag.analysis import load_run
from shaped_control.bag.writer import BagWriter
from shaped_control.cli import main
from shaped_control.core.errors import BagError
from shaped_control.core.metrics import compute_metrics
from shaped_control.core.parameters import resolve
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import simulate
from shaped_control.wire import RECORDER_INFO, RUN_INFO

pytestmark = pytest.mark.slow  # seconds each: bags recorded and analysed


def _stamp(t_ns: int) -> Time:
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def _reference(t_ns, sample):
    msg = JointTrajectory(joint_names=["m1"])
    msg.header.stamp = _stamp(t_ns)
    msg.points = [
        JointTrajectoryPoint(
            positions=[sample[0]], velocities=[sample[1]], accelerations=[sample[2]]
        )
    ]
    return serialize_message(msg)


def _joints(t_ns, names, position=(), velocity=(), effort=()):
    msg = JointState(
        name=list(names), position=list(position), velocity=list(velocity), effort=list(effort)
    )
    msg.header.stamp = _stamp(t_ns)
    return serialize_message(msg)


def write_run_bag(
    bag_dir, result, *, umax_n=75.0, with_info=True, skip_shaped_after=None, params=None,
    truth_delay_ns=0, steps=None, first_step=0, shaped_again=None, recorder_info=None,
):  # fmt: skip
    """``first_step``: the steps before it are not in the bag (a late recorder);
    ``shaped_again``: (first, stop, offset m): those steps' shaped references published
    once more, offset (a restarted shaper)."""
    with BagWriter(bag_dir) as writer:
        for topic, type_name in (
            ("/reference/raw", "trajectory_msgs/msg/JointTrajectory"),
            ("/reference/shaped", "trajectory_msgs/msg/JointTrajectory"),
            ("/plant/truth", "sensor_msgs/msg/JointState"),
            ("/plant/effort", "sensor_msgs/msg/JointState"),
            ("/controller/saturation", "sensor_msgs/msg/JointState"),
        ):
            writer.add_topic(topic, type_name)
        if with_info:
            info = params or resolve(
                {**SMC_SECTIONS, "plant": {"ros__parameters": {"umax_n": umax_n}}}
            )
            writer.add_metadata(RUN_INFO, {"params": json.dumps(info)})
        if recorder_info is not None:  # the recorder's own record (what it could not write)
            writer.add_metadata(RECORDER_INFO, recorder_info)
        for k, t in enumerate(result.t_s[:steps]):
            if k < first_step:
                continue
            t_ns = round(t * 1e9)
            writer.write("/reference/raw", _reference(t_ns, result.reference[k]), t_ns)
            if skip_shaped_after is None or k < skip_shaped_after:
                writer.write("/reference/shaped", _reference(t_ns, result.shaped[k]), t_ns)
            x1, v1, x2, v2 = result.state[k]
            truth_ns = t_ns + truth_delay_ns
            truth = _joints(truth_ns, ["m1", "m2"], [x1, x2], [v1, v2], [result.effort_n[k], 0.0])
            writer.write("/plant/truth", truth, truth_ns)
            writer.write("/plant/effort", _joints(t_ns, ["m1"], effort=[result.effort_n[k]]), t_ns)
            if result.command_n[k] != result.effort_n[k]:  # as the controller: clamped steps
                clamped = _joints(t_ns, ["m1"], effort=[result.command_n[k]])
                writer.write("/controller/saturation", clamped, t_ns)
        first, stop, offset = shaped_again or (0, 0, 0.0)
        for k in range(first, stop):
            t_ns = round(result.t_s[k] * 1e9)
            again = result.shaped[k] + np.array([offset, 0.0, 0.0])
            writer.write("/reference/shaped", _reference(t_ns, again), t_ns + 10**10)


SMC_SECTIONS = {
    "controller": {"ros__parameters": {"type": "smc"}},
    "shaper": {"ros__parameters": {"type": "zvd"}},
    "trajectory": {"ros__parameters": {"hold_s": 0.5}},
}


@pytest.fixture(scope="module")
def smc_run():
    return simulate(Scenario.from_params(SMC_SECTIONS))


def test_bag_analysis_equals_live_metrics(tmp_path, smc_run):
    write_run_bag(tmp_path / "run", smc_run)
    recorded = load_run(tmp_path / "run")
    assert not recorded.truncated
    assert recorded.dropped_samples == 0
    assert recorded.signals.umax_n == 75.0
    assert compute_metrics(recorded.signals) == compute_metrics(smc_run.signals())


def test_analyze_cli_json_and_plots(tmp_path, capsys, smc_run):
    write_run_bag(tmp_path / "a", smc_run)
    write_run_bag(tmp_path / "b", smc_run, skip_shaped_after=len(smc_run.t_s) - 100)
    code = main(
        [
            "analyze",
            str(tmp_path / "a"),
            str(tmp_path / "b"),
            "--json",
            "--plots",
            str(tmp_path / "png"),
        ]
    )
    out = capsys.readouterr()
    assert code == 0
    data = json.loads(out.out)
    assert set(data) == {str(tmp_path / "a"), str(tmp_path / "b")}
    live = compute_metrics(smc_run.signals()).to_dict()
    assert data[str(tmp_path / "a")]["m2"]["residual_vibration"] == pytest.approx(
        live["m2"]["residual_vibration"]
    )
    assert "100 samples lack a topic" in out.err
    for name in ("a_analysis.png", "b_analysis.png", "comparison_analysis.png"):
        assert (tmp_path / "png" / name).stat().st_size > 10_000


def test_bag_without_run_info_needs_umax(tmp_path, capsys, smc_run):
    write_run_bag(tmp_path / "run", smc_run, with_info=False)
    with pytest.raises(BagError, match=r"does not say the actuator limit \(no run information\)"):
        load_run(tmp_path / "run")
    assert main(["analyze", str(tmp_path / "run"), "--no-plots"]) == 2
    assert "give it with --umax N" in capsys.readouterr().err
    assert main(["analyze", str(tmp_path / "run"), "--umax", "75", "--no-plots"]) == 0
    captured = capsys.readouterr()
    assert "m2 residual deflection" in captured.out
    # the time model was not stored: the analysis says it read it from the stamps
    assert "the time model (lockstep) is read from the stamps" in captured.err


def test_time_model_is_read_from_stamps_only_with_a_note(tmp_path, smc_run):
    write_run_bag(tmp_path / "rt", smc_run, with_info=False, truth_delay_ns=300_000)
    recorded = load_run(tmp_path / "rt", umax_n=75.0)
    assert not recorded.lockstep and recorded.scenario is None
    assert recorded.notes == (
        "no run information: the time model (realtime) is read from the stamps: "
        f"0 of {len(smc_run.t_s)} truth samples have both references at their stamp",
    )


def test_run_info_lacking_a_node_is_said_and_never_filled_in(tmp_path, smc_run):
    params = resolve(SMC_SECTIONS)
    del params["trajectory"]
    write_run_bag(tmp_path / "part", smc_run, params=params)
    with pytest.raises(BagError, match="the run information lacks the values of trajectory"):
        load_run(tmp_path / "part")
    recorded = load_run(tmp_path / "part", umax_n=75.0)
    assert recorded.scenario is None and recorded.planned_end_s is None
    assert recorded.notes[0].startswith("the run information lacks the values of trajectory: ")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"plant": {"umax_n": "fast"}}, "plant.umax_n='fast' is not a number"),
        ({"controller": {"umax_n": [1, 2]}}, "controller.umax_n=[1, 2] is not a number"),
        ({"plant": {"mode": "warp"}}, "plant.mode='warp' is not a known choice"),
    ],
)
def test_invalid_run_info_is_refused_naming_the_value(tmp_path, capsys, smc_run, change, message):
    params = resolve(SMC_SECTIONS)
    for node, values in change.items():
        params[node] = {**params[node], **values}
    write_run_bag(tmp_path / "bad", smc_run, params=params)
    assert main(["analyze", str(tmp_path / "bad"), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: bag ") and message in err and "Traceback" not in err


def test_foreign_bag_is_a_clear_error(tmp_path, capsys):
    with BagWriter(tmp_path / "other") as writer:
        writer.add_topic("/chatter", "std_msgs/msg/String")
    assert main(["analyze", str(tmp_path / "other")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: bag ") and "is not a recording of the shaped_control graph" in err
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    assert main(["analyze", str(tmp_path / "junk.mcap")]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_a_realtime_bag_joins_each_truth_to_the_latest_reference(tmp_path, smc_run):
    params = resolve({**SMC_SECTIONS, "/**": {"ros__parameters": {"mode": "realtime"}}})
    write_run_bag(tmp_path / "rt", smc_run, params=params, truth_delay_ns=300_000)
    recorded = load_run(tmp_path / "rt")
    assert not recorded.lockstep
    assert len(recorded.signals.t_s) == len(smc_run.t_s)
    # each truth sample, 0.3 ms after its reference, pairs with that reference
    np.testing.assert_array_equal(recorded.signals.shaped_pos, smc_run.shaped[:, 0])
    live = compute_metrics(smc_run.signals())
    assert compute_metrics(recorded.signals).residual.residual_vibration == pytest.approx(
        live.residual.residual_vibration
    )


def test_a_partial_run_is_analysed_with_a_warning(tmp_path, capsys, smc_run):
    params = resolve(SMC_SECTIONS)
    write_run_bag(tmp_path / "cut", smc_run, params=params, steps=4000)
    recorded = load_run(tmp_path / "cut")
    assert recorded.ends_early
    assert recorded.planned_end_s == pytest.approx(6.0 + 0.6291, abs=1e-3)  # + ZVD duration
    assert main(["analyze", str(tmp_path / "cut"), "--no-plots"]) == 0
    assert (
        "ends at t = 3.999 s, before the shaped trajectory ends at 6.629 s"
        in capsys.readouterr().err
    )


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--umax", "-5"], "error: --umax=-5.0 is out of range"),
        (["--plots", "FILE"], "error: --plots "),
    ],
)
def test_bad_analyze_options(tmp_path, capsys, smc_run, extra, message):
    write_run_bag(tmp_path / "run", smc_run)
    (tmp_path / "FILE").write_text("a file, not a folder")
    extra = [str(tmp_path / "FILE") if arg == "FILE" else arg for arg in extra]
    assert main(["analyze", str(tmp_path / "run"), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and "Traceback" not in err
