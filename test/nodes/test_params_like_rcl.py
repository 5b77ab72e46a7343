"""config reads a params file as rcl itself does: the same values, the same refusals (issue 8)."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from shaped_control.config import check_params_file
from shaped_control.core.errors import ConfigError

pytestmark = pytest.mark.ros

#: Scalars whose type YAML's own schema and rcl disagree on, or that C's strtol/strtod read.
FORMS = {
    "b_y": "y", "b_no": "no", "b_on": "On", "q_true": "'true'", "i_oct": "010", "i_hex": "0x1f",
    "i_neg": "-12", "d_08": "08", "d_exp": "1e5", "d_dot": "1.", "d_lead": ".25",
    "d_hex": "0x1p-2", "d_inf": "-.inf", "s_null": "null", "s_tilde": "~", "s_under": "1_000",
    "s_big": "1e400", "d_int_overflow": "99999999999999999999", "s_word": "zvd",
    "l_ints": "[1, 2]", "l_floats": "[2.0, 8.5]", "l_bools": "[y, false]",
    "l_strings": "[a, 'b']",
}  # fmt: skip


def _read_by_rcl(path) -> dict[str, object]:
    context = Context()
    rclpy.init(args=["test", "--ros-args", "--params-file", str(path)], context=context)
    try:
        node = Node("probe", context=context)
        try:
            return {name: p.value for name, p in node._parameter_overrides.items()}
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_every_scalar_form_is_read_with_rcls_value_and_type(tmp_path):
    path = tmp_path / "forms.yaml"
    lines = "".join(f"    {name}: {raw}\n" for name, raw in FORMS.items())
    path.write_text(f"probe:\n  ros__parameters:\n    ns:\n      kp: 1.0\n{lines}")
    ours = check_params_file(path)["probe"]["ros__parameters"]
    theirs = _read_by_rcl(path)
    assert set(ours) == set(theirs) == {*FORMS, "ns.kp"}
    for name, given in theirs.items():
        mine = ours[name]
        value = given if isinstance(given, bool | int | float | str) else list(given)
        assert mine == value and type(mine) is type(value), (name, mine, value)
        if isinstance(mine, list):
            assert [type(v) for v in mine] == [type(v) for v in value], name


@pytest.mark.parametrize(
    "text",
    [
        "base: &b\n  ros__parameters: {kp: 1.0}\nprobe: *b\n",
        "probe:\n  ros__parameters:\n    b: [2, 8.0]\n",
        "probe:\n  ros__parameters:\n",
        "probe:\n  ros__parameters:\n    kp:\n",
    ],
    ids=["alias", "mixed list", "null ros__parameters", "empty value"],
)
def test_what_rcl_refuses_is_refused(tmp_path, text):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError):
        check_params_file(path)
    with pytest.raises(Exception, match="Couldn't parse params file"):
        _read_by_rcl(path)


def test_a_repeated_section_that_rcl_applies_twice_is_refused(tmp_path):
    path = tmp_path / "twice.yaml"
    path.write_text("probe:\n  ros__parameters: {a: 1}\nprobe:\n  ros__parameters: {b: 2}\n")
    assert _read_by_rcl(path) == {"a": 1, "b": 2}  # rcl: both copies; YAML: the last only
    with pytest.raises(ConfigError, match="repeats the key 'probe'"):
        check_params_file(path)
