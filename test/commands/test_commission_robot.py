"""`commission --robot`: refused without its limits, before ROS starts; the params it writes.

Every refusal here happens before a ROS process exists, so nothing can reach a command
topic. The end-to-end run against the MuJoCo crane is test/nodes/test_commission_robot_crane.py.
"""

from __future__ import annotations

import math

import pytest
import yaml

from shaped_control.bag.cdr_layouts import joint_state_layout
from shaped_control.bag.writer import BagWriter
from shaped_control.cli import main
from shaped_control.commands.commission.robot_compute import (
    RobotRequest,
    checked_shapers,
    lasting_mode,
    settle_s,
    shaper_section,
    vibration,
)
from shaped_control.commands.commission.robot_report import robot_table
from shaped_control.config import ROS_PARAMETERS, params_file_text
from shaped_control.core.errors import ConfigError
from shaped_control.core.excitation import JointCommand, JointLimits
from shaped_control.core.identify import Detection, Identification, IdentifiedMode
from shaped_control.core.joint_shapers import COMMAND_SHAPER

LIMITS = ["--span", "-1", "1.5", "--max-velocity", "0.5", "--max-acceleration", "1"]
ROBOT = ["commission", "--robot", "--joint", "trolley"]


def refused(capsys, argv: list[str], why: str) -> None:
    """``shaped-control ARGV``: status 2 and one ``error:`` line saying ``why``; no output."""
    code = main(argv)
    out = capsys.readouterr()
    assert code == 2, out.err
    assert out.err.startswith("error: ") and out.err.count("\n") == 1, out.err
    assert why in out.err and out.out == ""


@pytest.mark.parametrize(
    ("argv", "why"),
    [
        (["commission", "--robot", *LIMITS], "--robot needs --joint (the joint to commission)"),
        ([*ROBOT, "--max-velocity", "0.5", "--max-acceleration", "1"],
         "--robot needs --span (the joint's position span LOW HIGH): nothing is sent"),
        ([*ROBOT, "--span", "-1", "1", "--max-acceleration", "1"],
         "--robot needs --max-velocity (the joint's velocity limit)"),
        ([*ROBOT, "--span", "-1", "1", "--max-velocity", "1"],
         "--robot needs --max-acceleration (the joint's acceleration limit)"),
        ([*ROBOT, "--span", "1", "-1", "--max-velocity", "1", "--max-acceleration", "1"],
         "--span 1.0 -1.0 is inverted or empty: expected LOW < HIGH"),
        ([*ROBOT, "--span", "-1", "nan", "--max-velocity", "1", "--max-acceleration", "1"],
         "--span -1.0 nan: nan is not finite"),
        ([*ROBOT, "--span", "-1", "1", "--max-velocity", "inf", "--max-acceleration", "1"],
         "--max-velocity inf is not finite"),
        ([*ROBOT, "--span", "-1", "1", "--max-velocity", "1", "--max-acceleration", "-3"],
         "--max-acceleration=-3.0"),
        ([*ROBOT, *LIMITS, "--joints", "hoist,cart"], "--joints 'hoist,cart' does not hold"),
        ([*ROBOT, *LIMITS, "--joints", "trolley,trolley"], "repeats"),
        ([*ROBOT, *LIMITS, "--shapers", "zv,negative"], "--shapers 'zv,negative': expected"),
        ([*ROBOT, *LIMITS, "--move-distance", "0"], "--move-distance"),
        ([*ROBOT, *LIMITS, "--sample-period", "nan"], "--sample-period"),
        ([*ROBOT, *LIMITS, "--sample-period", "1e-300"], "--sample-period=1e-300 is out of range"),
        ([*ROBOT, *LIMITS, "--move-distance", "1e308"],
         "--move-distance=1e+308 is out of range: expected --move-distance <= 2.5"),
        ([*ROBOT, *LIMITS, "--excitation-distance", "3"], "--excitation-distance=3.0"),
        ([*ROBOT, *LIMITS, "--quiet-s", "1e9"], "--quiet-s=1000000000.0 is out of range"),
        ([*ROBOT, *LIMITS, "--umax", "1e308"], "--umax"),
        ([*ROBOT, *LIMITS, "--offline"], "--offline does not go with --robot"),
        (["commission", "--joint", "trolley"], "--joint goes with --robot"),
        (["commission", *LIMITS], "--span goes with --robot"),
    ],
)  # fmt: skip
def test_a_robot_commissioning_without_its_limits_is_one_line_and_2(capsys, tmp_path, argv, why):
    refused(capsys, [*argv, "--out", str(tmp_path)], why)
    assert not any(tmp_path.iterdir())  # no run folder: nothing started


def request(**changes) -> RobotRequest:
    values = dict(
        command=JointCommand(
            "trolley", ("trolley", "hoist"), "commands", "mujoco_plant", "/joint_states", 0.01
        ),
        limits=JointLimits(-1.0, 1.5, 0.5, 1.0), excitation_m=0.2, move_m=0.5,
        quiet_s=20.0, window_s=10.0, settle_s=None, shapers=("zvd", "zv"), tolerance=0.05,
        umax_n=math.inf, max_wn=20.0, min_segment_s=1.0,
    )  # fmt: skip
    values.update(changes)
    return RobotRequest(**values)


MODE = IdentifiedMode(3.11, 0.0087, 0.001, 0.0001, "structural", None, {})


def test_the_written_section_reads_back_by_the_command_shapers_rules():
    section = shaper_section(request(), MODE, "ei")
    text = params_file_text({COMMAND_SHAPER: {ROS_PARAMETERS: section}})
    loaded = yaml.safe_load(text)[COMMAND_SHAPER][ROS_PARAMETERS]
    trolley, hoist = checked_shapers(loaded)
    assert loaded["joints"] == ["trolley", "hoist"] and loaded["input"] == "commands"
    assert trolley.delays[-1] * trolley.dt_s == pytest.approx(2 * math.pi / 3.11, rel=0.01)
    assert hoist.delays.tolist() == [0]  # held joints pass through
    assert loaded["trolley"]["tolerance"] == 0.05


@pytest.mark.parametrize(
    ("change", "why"),
    [
        ({"sample_period_s": 0.0}, "command_shaper.sample_period_s=0.0 is out of range"),
        ({"input": "cmd"}, "command_shaper.input='cmd' is not a known choice"),
        ({"trolley": {"type": "zv", "wn_rad_s": -1.0}}, "command_shaper.trolley.wn_rad_s=-1.0"),
        ({"gain": 1.0}, "command_shaper.gain is not a parameter of the command shaper"),
    ],
)
def test_a_section_the_node_would_refuse_is_refused_by_name(change, why):
    section = {**shaper_section(request(), MODE, "zv"), **change}
    with pytest.raises(ConfigError, match=why.replace(".", r"\.")):
        checked_shapers(section)


def test_the_settling_wait_follows_the_damping_found_or_the_option():
    decay = settle_s(request(), MODE)
    assert math.exp(-MODE.zeta * MODE.wn_rad_s * decay) == pytest.approx(0.02)
    assert settle_s(request(settle_s=3.0), MODE) == 3.0
    undamped = IdentifiedMode(3.11, 0.0, 0.0, 0.0, "structural", None, {})
    assert settle_s(request(), undamped) == 600.0  # MAX_SETTLE_S


def _mode(wn: float, zeta: float, amplitude: float) -> IdentifiedMode:
    return IdentifiedMode(
        wn, zeta, 0.0, 0.0, "structural", None, {"effort": Detection(amplitude, 0.01)}
    )


def test_the_mode_written_is_the_one_that_lasts_not_the_largest():
    # the MuJoCo arm's shoulder just after a move: its follower's own mode four times the
    # payload swing's amplitude, gone in half a second (as the arm's bag shows them)
    follower, swing = _mode(10.88, 0.476, 37.5), _mode(3.428, 0.0102, 5.77)
    found = Identification([follower, swing], [], [], {}, (1.0, 20.0), 0.01)
    assert lasting_mode(found) is swing
    undamped = _mode(5.0, 0.0, 0.1)
    assert (
        lasting_mode(Identification([swing, undamped], [], [], {}, (1.0, 20.0), 0.01)) is undamped
    )
    with pytest.raises(ConfigError, match="no structural mode was identified in effort"):
        lasting_mode(Identification([], [], [], {}, (1.0, 20.0), 0.01))


def test_the_table_puts_each_shapers_delay_beside_its_reduction():
    mode = {"wn_rad_s": 3.1122, "wn_std_rad_s": 1e-5, "zeta": 0.0087, "zeta_std": 2e-6,
            "wd_rad_s": 3.1120}  # fmt: skip
    summary = {
        "excitation": {"identified": mode, "truth_wd_rad_s": 3.1092, "wd_error": 0.0009},
        "verification": {
            "signal": "payload horizontal position (truth) [m]",
            "window": {"offset_s": 4.04, "length_s": 10.0},
            "rows": [
                {"run": "zvd", "delay_s": 2.02, "residual": 0.00157, "reduction": 0.9933},
                {"run": "unshaped", "delay_s": 0.0, "residual": 0.2348, "reduction": 0.0},
            ],
        },
    }
    lines = robot_table(summary).splitlines()
    assert "identified +0.09%" in lines[1]
    assert "window 4.04 s to 14.04 s after each move's start" in lines[2]
    assert lines[-2].split() == ["zvd", "2.020", "0.00157", "99.3", "%"]


def test_without_a_payload_truth_the_joints_effort_is_the_vibration_measured(tmp_path):
    layout = joint_state_layout(("trolley", "hoist"), 2, 2, 2)
    with BagWriter(tmp_path / "bag") as writer:
        writer.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        for k in range(5):
            stamp_ns = k * 10_000_000
            writer.write("/joint_states", layout.pack(stamp_ns, [0, 1, 0, 0, 0.5 * k, 9]), stamp_ns)
    t_s, signal, what = vibration(tmp_path / "bag", request())
    assert t_s.tolist() == [0.0, 0.01, 0.02, 0.03, 0.04]
    assert signal.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert what == "effort of trolley (no payload truth recorded)"
