"""Bags that no graph could have written: the analysis refuses them in one line, naming why.

The bags are real MCAP files from the project's writer, edited where a writer would never
go (bytes that are not UTF-8, values that are not finite); ``analyze`` must answer each
with ``error: ...`` and status 2, and JSON output must stay JSON.
"""

import json
import shutil

import pytest
import test_analysis as recorded
from test_analysis import SMC_SECTIONS, write_run_bag

from shaped_control.bag.analysis import load_run
from shaped_control.cli import main
from shaped_control.core.errors import BagError
from shaped_control.core.parameters import resolve
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import simulate

pytestmark = pytest.mark.slow  # seconds each: bags recorded and analysed

SHORT = {
    **SMC_SECTIONS,
    "trajectory": {
        "ros__parameters": {
            "start_delay_s": 0.1,
            "ramp_s": 0.3,
            "wait_s": 1.5,
            "return_s": 0.3,
            "hold_s": 0.2,
        }
    },
}


@pytest.fixture(scope="module")
def run():
    return simulate(Scenario.from_params(SHORT))


def analyze(capsys, *argv):
    code = main(["analyze", *map(str, argv), "--no-plots"])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_refused(code, err, *expected):
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for text in expected:
        assert text in lines[-1], err


def _patched_joints(monkeypatch, edit):
    original = recorded._joints
    monkeypatch.setattr(recorded, "_joints", lambda *a, **k: edit(original, *a, **k))


def test_joint_names_that_are_not_utf8(tmp_path, capsys, monkeypatch, run):
    _patched_joints(monkeypatch, lambda f, *a, **k: f(*a, **k).replace(b"m2\x00", b"\xff2\x00"))
    write_run_bag(tmp_path / "bag", run, params=resolve(SHORT))
    code, _, err = analyze(capsys, tmp_path / "bag")
    assert_refused(code, err, "/plant/truth at log time 0 ns", "a string that is not UTF-8")


@pytest.mark.parametrize(
    ("bad", "field"), [("position", "position of m2"), ("effort", "effort of m1")]
)
@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_truth_is_refused_naming_the_sample(
    tmp_path, capsys, monkeypatch, run, bad, field, value
):
    def edit(original, t_ns, names, position=(), velocity=(), effort=()):
        if t_ns == 1_000_000_000 and len(names) == 2:
            position, effort = list(position), list(effort)
            (position if bad == "position" else effort)[1 if bad == "position" else 0] = value
        return original(t_ns, names, position, velocity, effort)

    _patched_joints(monkeypatch, edit)
    write_run_bag(tmp_path / "bag", run, params=resolve(SHORT))
    with pytest.raises(BagError, match=f"/plant/truth {field} is {value} at stamp 1000000000 ns"):
        load_run(tmp_path / "bag")
    code, out, err = analyze(capsys, tmp_path / "bag", "--json")
    assert_refused(code, err, "non-finite in 1 of")
    assert out == ""


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (-5.0, "controller.umax_n=-5.0 is out of range"),
        (float("nan"), "controller.umax_n=nan is not finite"),
        (float("inf"), "controller.umax_n=inf is not finite"),
        ("75", "controller.umax_n='75' is not a number"),
        ([75.0], "controller.umax_n=[75.0] is not a number"),
    ],
)
def test_impossible_actuator_limits_in_the_run_information(tmp_path, capsys, run, value, message):
    params = resolve(SHORT)
    params["controller"] = {**params["controller"], "umax_n": value}
    write_run_bag(tmp_path / "bag", run, params=params)  # json.dumps writes NaN, Infinity
    code, out, err = analyze(capsys, tmp_path / "bag", "--json")
    assert_refused(code, err, "its run information is not a valid run", message)
    assert out == ""


def test_metadata_yaml_that_is_not_utf8(tmp_path, capsys, run):
    write_run_bag(tmp_path / "bag", run, params=resolve(SHORT))
    (tmp_path / "bag" / "metadata.yaml").write_bytes(b"rosbag2_bagfile_information: \xff\xfe")
    code, _, err = analyze(capsys, tmp_path / "bag")
    assert_refused(code, err, "metadata.yaml is not rosbag2 metadata: not UTF-8 text")


def test_mcap_metadata_that_is_not_utf8(tmp_path, capsys, run):
    write_run_bag(tmp_path / "bag", run, params=resolve(SHORT))
    (mcap,) = (tmp_path / "bag").glob("*.mcap")
    data = mcap.read_bytes()
    assert b'"type": "smc"' in data
    mcap.write_bytes(data.replace(b'"type": "smc"', b'"type": "\xffmc"'))
    code, _, err = analyze(capsys, tmp_path / "bag")
    assert_refused(code, err, "utf-8")


@pytest.mark.parametrize("cut", [0, 8, 20, 300])
def test_cut_and_corrupt_files_are_one_line(tmp_path, capsys, run, cut):
    write_run_bag(tmp_path / "bag", run, params=resolve(SHORT))
    (mcap,) = (tmp_path / "bag").glob("*.mcap")
    data = mcap.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[:cut])
    code, _, err = analyze(capsys, tmp_path / "cut.mcap")
    assert "Traceback" not in err
    assert code == 2 and err.strip().splitlines()[-1].startswith("error: "), err
    flipped = bytearray(data)
    flipped[len(data) // 2 : len(data) // 2 + 64] = b"\xff" * 64
    (tmp_path / "flip.mcap").write_bytes(bytes(flipped))
    code, _, err = analyze(capsys, tmp_path / "flip.mcap")
    assert code == 2 and err.startswith("error: ") and "Traceback" not in err


def test_a_file_cut_in_half_is_analysed_up_to_its_last_chunk(tmp_path, capsys, run):
    write_run_bag(tmp_path / "bag", run, params=resolve(SHORT))
    (mcap,) = (tmp_path / "bag").glob("*.mcap")
    data = mcap.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    code, out, err = analyze(capsys, tmp_path / "cut.mcap", "--json")
    assert code == 0 and "was never finished" in err and "Traceback" not in err
    assert json.loads(out)[str(tmp_path / "cut.mcap")]["effort"]["peak"] > 0


def test_two_copies_of_a_bag_are_both_kept_and_told_apart(tmp_path, capsys, run):
    write_run_bag(tmp_path / "r1" / "x_bag", run, params=resolve(SHORT))
    shutil.copytree(tmp_path / "r1", tmp_path / "r2")
    one, two = tmp_path / "r1" / "x_bag", tmp_path / "r2" / "x_bag"
    code = main(
        ["analyze", str(one), str(two), str(one), "--json", "--plots", str(tmp_path / "png")]
    )
    out = capsys.readouterr().out
    assert code == 0
    data = json.loads(out)
    assert list(data) == [str(one), str(two), f"{one} #2"]
    assert data[str(one)] == data[str(two)] == data[f"{one} #2"]
    names = sorted(p.name for p in (tmp_path / "png").iterdir())
    assert names == [
        "comparison_analysis.png",
        "r1_x_2_analysis.png",
        "r1_x_analysis.png",
        "r2_x_analysis.png",
    ]
    assert main(["analyze", str(one), str(two), "--no-plots"]) == 0
    table = capsys.readouterr().out
    assert "r1/x" in table.splitlines()[0] and "r2/x" in table.splitlines()[0]
    assert f"r1/x: {one}\n" in table


def test_a_bag_whose_residual_window_is_empty_is_named(tmp_path, capsys, run):
    write_run_bag(tmp_path / "a", run, params=resolve(SHORT))
    code, _, err = analyze(capsys, tmp_path / "a", "--settle-s", "100")
    assert_refused(code, err, f"bag {tmp_path / 'a'}: the residual window is empty")


def test_a_stamp_published_again_with_another_value_is_named_and_the_first_kept(
    tmp_path, capsys, run
):
    """A restarted shaper re-publishing its rebuilt history: analyze says which it kept."""
    write_run_bag(tmp_path / "once", run, params=resolve(SHORT))
    write_run_bag(tmp_path / "twice", run, params=resolve(SHORT), shaped_again=(500, 1500, 0.066))
    code, out, err = analyze(capsys, tmp_path / "once", "--json")
    assert code == 0 and "two different values" not in err
    again, out_again, err = analyze(capsys, tmp_path / "twice", "--json")
    assert again == 0, err
    assert (
        "/reference/shaped: 1000 stamps carry two different values (t = 0.500 to 1.499 s, up to 0.066 apart"
        in err
    )
    assert "the first value recorded, which the loop received first, is kept" in err
    assert json.loads(out_again)[str(tmp_path / "twice")] == json.loads(out)[str(tmp_path / "once")]
    # the same stamp with the same value (a looped replay) is no conflict
    write_run_bag(tmp_path / "same", run, params=resolve(SHORT), shaped_again=(500, 1500, 0.0))
    code, _, err = analyze(capsys, tmp_path / "same")
    assert code == 0 and "two different values" not in err


def test_a_bag_that_misses_the_first_steps_says_so(tmp_path, capsys, run):
    """A recorder started late: the bag begins at step 1000, and analyze says so."""
    write_run_bag(tmp_path / "late", run, params=resolve(SHORT), first_step=1000)
    code, _, err = analyze(capsys, tmp_path / "late")
    assert code == 0, err
    assert (
        "the bag does not begin at the run's first step: its first sample is t=1.000 s (step 1000)"
        in err
    )
    write_run_bag(tmp_path / "whole", run, params=resolve(SHORT))
    code, _, err = analyze(capsys, tmp_path / "whole")
    assert code == 0 and "does not begin" not in err


def test_a_recording_stopped_by_a_full_disk_says_why_and_how_much(tmp_path, capsys, run):
    """The recorder's final record names the write failure: analyze repeats it, with the count."""
    failure = "cannot write x.mcap: No space left on device"
    info = {"write_failure": failure, "not_written": "40619", "lost": "{}"}
    write_run_bag(tmp_path / "full", run, params=resolve(SHORT), steps=1500, recorder_info=info)
    code, _, err = analyze(capsys, tmp_path / "full")
    assert code == 0, err
    assert f"the recording stopped early ({failure}): 40619 messages the recorder" in err
    write_run_bag(tmp_path / "whole", run, params=resolve(SHORT), recorder_info={"lost": "{}"})
    code, _, err = analyze(capsys, tmp_path / "whole")
    assert code == 0 and "stopped early" not in err


def _foreign_bag(path, truth_type, *, definition=b"float64 data\n", type_hash="", truth=None):
    """An MCAP file of another project: /plant/truth of ``truth_type`` (its messages
    ``truth(t_ns)``), the references as the graph's, at two steps."""
    from mcap.writer import Writer

    from shaped_control.bag import schemas

    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2")
        channels = {}
        for topic, type_name in (
            ("/reference/raw", "trajectory_msgs/msg/JointTrajectory"),
            ("/reference/shaped", "trajectory_msgs/msg/JointTrajectory"),
            ("/plant/truth", truth_type),
        ):
            own = topic != "/plant/truth"
            text = schemas.message_definition(type_name).encode() if own else definition
            schema = writer.register_schema(type_name, "ros2msg", text)
            metadata = {"topic_type_hash": type_hash} if not own and type_hash else {}
            channels[topic] = writer.register_channel(topic, "cdr", schema, metadata)
        for t_ns in (0, 1_000_000):
            for topic, channel in channels.items():
                if topic != "/plant/truth":
                    data = recorded._reference(t_ns, [0.0, 0.0, 0.0])
                else:
                    data = truth(t_ns) if truth else b"\x00\x01\x00\x00" + bytes(8)
                writer.add_message(channel, t_ns, data, t_ns)
        writer.finish()


@pytest.mark.parametrize(
    ("type_name", "shown"),
    [
        (
            "std_msgs/msg/Float64",
            "has type std_msgs/msg/Float64, expected sensor_msgs/msg/JointState",
        ),
        ("not a type!", "has type 'not a type!' (not a type name), expected sensor_msgs"),
        ("", "has type '' (not a type name)"),
    ],
)
def test_a_topic_of_another_type_is_named_with_both_types(tmp_path, capsys, type_name, shown):
    _foreign_bag(tmp_path / "other.mcap", type_name)
    code, _, err = analyze(capsys, tmp_path / "other.mcap", "--umax", 75)
    assert_refused(code, err, "/plant/truth", shown)


def test_the_right_type_name_with_another_definition_is_refused(tmp_path, capsys):
    _foreign_bag(
        tmp_path / "fork.mcap",
        "sensor_msgs/msg/JointState",
        type_hash="RIHS01_" + "0" * 64,
        truth=lambda t: recorded._joints(t, ["m1", "m2"], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]),
    )
    code, _, err = analyze(capsys, tmp_path / "fork.mcap", "--umax", 75)
    assert_refused(code, err, "/plant/truth has type sensor_msgs/msg/JointState with another")


@pytest.mark.parametrize(
    ("joints", "missing"),
    [
        ((["m1"], [0.0], [0.0], [0.0]), "no position for joint m2"),
        ((["m1", "m2"], [0.0, 0.0], [], []), "no effort for joint m1"),
    ],
)
def test_a_message_without_a_wanted_field_is_named(tmp_path, capsys, joints, missing):
    truth = lambda t: recorded._joints(t, *joints)  # noqa: E731
    _foreign_bag(tmp_path / "short.mcap", "sensor_msgs/msg/JointState", truth=truth)
    code, _, err = analyze(capsys, tmp_path / "short.mcap", "--umax", 75)
    assert_refused(code, err, "/plant/truth", missing)


def test_truth_bytes_that_are_not_a_joint_state_are_one_line(tmp_path, capsys):
    junk = b"\x00\x01\x00\x00\xff"
    _foreign_bag(tmp_path / "junk.mcap", "sensor_msgs/msg/JointState", truth=lambda t: junk)
    code, _, err = analyze(capsys, tmp_path / "junk.mcap", "--umax", 75)
    assert_refused(code, err, "/plant/truth at log time 0 ns")
