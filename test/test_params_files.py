"""Params files and -p values are read as rcl reads them, or refused in one line (issue 8)."""

import math
import subprocess
import sys
from pathlib import Path

import pytest

from shaped_control.config import check_params_file, cli_override, parse_value, resolve_run
from shaped_control.core.errors import MESSAGE_CHARS, ConfigError

ROOT = Path(__file__).resolve().parents[1]
SECTION = "controller:\n  ros__parameters:\n"


@pytest.mark.parametrize(
    ("raw", "value"),
    [
        ("y", True), ("Off", False), ("'yes'", "yes"), ("010", 8), ("0x10", 16), ("-7", -7),
        ("08", 8.0), ("1e5", 100000.0), (".5", 0.5), ("1.", 1.0), ("-.inf", -math.inf),
        ("0x1p3", 8.0), ("null", "null"), ("~", "~"), ("1_000", "1_000"), ("1e400", "1e400"),
        ("99999999999999999999", 1e20), ('"5"', "5"), ("[1, 2]", [1, 2]), ("zv", "zv"),
    ],
)  # fmt: skip
def test_a_value_is_typed_as_rcl_types_it(raw, value):
    parsed = parse_value(raw)
    assert parsed == value and type(parsed) is type(value)


def _refusal(tmp_path: Path, content: bytes) -> str:
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    with pytest.raises(ConfigError) as caught:
        check_params_file(path)
    message = str(caught.value)
    assert "\n" not in message and "bad.yaml" in message
    return message


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (bytes(range(256)), "is not UTF-8 text (byte 0x80 at offset 128)"),
        ("shaper:\n  ros__parameters: {zeta: 0.1}\n".encode("utf-16"), "is not UTF-8 text"),
        (b"a: " + b"[" * 5000 + b"]" * 5000, "exceeded maximum nesting depth"),
        ((SECTION + "    kp: [[1.0]]\n").encode(), "inside the list 'controller/ros__parameters/kp'"),
        (b"a: " + b"{a: " * 5000 + b"}" * 5000, "nests deeper than 32 levels"),
        (b"/**:\n  ros__parameters:\n    use_sim_time: \"yes\"\n",
         "/**.use_sim_time='yes' is not a boolean"),
        ((SECTION + "    kp: 5.0\n" + SECTION + "    ki: 1.0\n").encode(),
         "repeats the key 'controller' (first at line 1) at the top level: ROS would apply both"),
        ((SECTION + "    kp: 5.0\n    kp: 6.0\n").encode(),
         "repeats the key 'kp' (first at line 3) in 'controller/ros__parameters'"),
        (b"controller:\n  ros__parameters: {kp: 1.0}\n/controller:\n  ros__parameters: {}\n",
         "sections 'controller' and '/controller' configure one node"),
        (b"base: &b\n  ros__parameters: {kp: 5.0}\ncontroller: *b\n", "has an anchor (&b)"),
        ((SECTION + "    kp: *x\n").encode(), "uses an alias"),
        ((SECTION + "    kp: !!str 5\n").encode(), "has a tag"),
        ((SECTION + "    smc_m1_bounds_kg: [2, 8.0]\n").encode(),
         "mixes int and float in the list 'controller/ros__parameters/smc_m1_bounds_kg'"),
        (SECTION.encode(), "gives 'controller/ros__parameters' no value: ROS refuses"),
        ((SECTION + "    kp:\n").encode(), "gives 'controller/ros__parameters/kp' no value"),
        (b"a: 1\n---\nb: 2\n", "more than one YAML document"),
        (b"controller:\n  ros__parameters: {kp: 1.0\n", "is not valid YAML: "),
        (b"controller:\n  ros__parameters: {}\n  kp: 1.0\n", "has 'kp' beside 'ros__parameters'"),
    ],
)  # fmt: skip
def test_a_file_rcl_would_read_otherwise_is_refused_in_one_line(tmp_path, content, expected):
    assert expected in _refusal(tmp_path, content)


def test_an_empty_list_is_read_as_one_and_checked_by_the_table(tmp_path):
    # rcl leaves a parameter set to [] unset; ros2 param dump writes [] for an empty array,
    # and a dump must feed back: the empty list is read, and the table says if it fits
    path = tmp_path / "empty.yaml"
    path.write_text(SECTION + "    smc_m1_bounds_kg: []\n")
    assert check_params_file(path)["controller"]["ros__parameters"] == {"smc_m1_bounds_kg": []}
    with pytest.raises(ConfigError, match=r"smc_m1_bounds_kg=\[\] has 0 values: expected 2"):
        resolve_run([path])
    path.write_text("shaper:\n  ros__parameters:\n    extra_modes_wn_rad_s: []\n")
    assert resolve_run([path]).values["shaper"]["extra_modes_wn_rad_s"] == ()


def test_a_parameter_namespace_is_a_dotted_name_as_in_rcl(tmp_path):
    path = tmp_path / "ns.yaml"
    path.write_text(SECTION + "    pid:\n      kp: 5.0\n")
    assert check_params_file(path)["controller"]["ros__parameters"] == {"pid.kp": 5.0}
    with pytest.raises(ConfigError, match=r"controller.pid.kp is not a parameter of controller"):
        resolve_run([path])


def test_a_huge_value_is_shown_shortened(tmp_path):
    with pytest.raises(ConfigError) as caught:
        resolve_run([], [cli_override("controller.kp=" + "x" * 10_000_000)])
    message = str(caught.value)
    assert message.startswith("controller.kp='xxx") and "…" in message
    assert len(message) < 120


def test_every_error_is_one_line_of_bounded_length():
    error = ConfigError("a\nb  c" + "y" * 10 * MESSAGE_CHARS + " expected z")
    assert "\n" not in str(error) and len(str(error)) <= MESSAGE_CHARS
    assert str(error).startswith("a b cyyy") and str(error).endswith("expected z")


def test_a_file_too_large_or_endless_is_refused_before_it_is_read(tmp_path):
    with pytest.raises(ConfigError, match=r"'/dev/zero' is larger than 16 MiB"):
        check_params_file("/dev/zero")


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (b"\xff\xfe\x00garbage", "is not UTF-8 text"),
        (b"a: " + b"[" * 5000, "exceeded maximum nesting depth"),
        (b"/**:\n  ros__parameters: {use_sim_time: 'yes'}\n", "use_sim_time='yes' is not a boolean"),
    ],
)  # fmt: skip
def test_simulate_refuses_a_bad_file_with_exit_2_and_no_traceback(tmp_path, content, expected):
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control", "simulate", "--params-file", str(path)],
        capture_output=True, text=True, timeout=60, check=False, cwd=ROOT,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.startswith("error: params file ") and done.stderr.count("\n") == 1
    assert expected in done.stderr
