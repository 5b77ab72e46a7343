"""A single node applies exactly the params-file sections rcl applies to its real name (issue 21).

Each case gives a params file with many sections, the remap rules a node is started with,
and compares what ``RosArguments.node_values`` gives the node with what rclpy itself puts in
``Node._parameter_overrides`` for a node created with the same ROS arguments.
"""

from __future__ import annotations

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from shaped_control.config import RosArguments, node_fqn, rcl_applies

pytestmark = pytest.mark.ros

#: Every section sets ``kp`` to a value of its own, and a name only it sets.
SECTIONS = [
    "controller", "/controller", "other", "/ns/other", "/ns/controller", "/**",
    "/*", "/*/other", "/**/other", "/**/controller", "/ns/*", "/ns/**", "/*/*", "/x/ns/other",
    "planner", "controller_manager",
]  # fmt: skip

REMAPS = [
    [],
    ["-r", "__node:=other"],
    ["-r", "__ns:=/ns"],
    ["-r", "__ns:=/ns", "-r", "__node:=other"],
    ["-r", "controller:__node:=other"],
    ["-r", "plant:__node:=other"],  # another node's rule: not this one's
    ["-r", "__name:=other", "-r", "__node:=ignored"],  # the first rule wins
    ["-r", "__ns:=/x/ns", "-r", "__node:=other"],
]


def _file(tmp_path, sections):
    text = "".join(
        f"{name!r}:\n  ros__parameters: {{kp: {i}.5, only_{i}: {i}}}\n"
        for i, name in enumerate(sections)
    )
    path = tmp_path / "shared.yaml"
    path.write_text(text)
    return path


def _rcl_overrides(args, name="controller"):
    context = Context()
    rclpy.init(args=["test", "--ros-args", *args], context=context)
    try:
        node = Node(name, context=context)
        try:
            fqn = node.get_fully_qualified_name()
            return fqn, {key: p.value for key, p in node._parameter_overrides.items()}
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


@pytest.mark.parametrize("remaps", REMAPS, ids=lambda r: " ".join(r) or "no remap")
def test_the_node_is_given_exactly_what_rcl_gives_it(tmp_path, remaps):
    sections = [s for s in SECTIONS if s != "/controller"]  # one node, one section
    args = ["--params-file", str(_file(tmp_path, sections)), *remaps]
    fqn, theirs = _rcl_overrides(args)
    arguments = RosArguments.parse(args)
    assert node_fqn("controller", arguments.remaps) == fqn
    assert arguments.node_values("controller") == theirs


def test_a_controller_section_sets_nothing_on_a_renamed_or_moved_node(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("controller:\n  ros__parameters: {kp: 300.0}\n")
    for remap in ("__node:=other", "__ns:=/ns"):
        args = ["--params-file", str(path), "-r", remap]
        assert RosArguments.parse(args).node_values("controller") == {}
        assert _rcl_overrides(args)[1] == {}


def test_dump_form_and_plain_form_are_one_node(tmp_path):
    args = ["--params-file", str(_file(tmp_path, ["/controller", "/**"]))]
    assert RosArguments.parse(args).node_values("controller") == _rcl_overrides(args)[1]


def test_p_options_and_files_merge_in_argument_order_as_rcl_merges_them(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("controller:\n  ros__parameters: {kp: 200.0}\n")
    for args in (
        ["-p", "kp:=300.0", "--params-file", str(path)],
        ["--params-file", str(path), "-p", "kp:=300.0"],
        ["-p", "controller:kp:=1.0", "--params-file", str(path)],
    ):
        assert RosArguments.parse(args).node_values("controller") == _rcl_overrides(args)[1]


@pytest.mark.parametrize(
    ("section", "fqn", "applies"),
    [
        ("controller", "/controller", True),
        ("/controller", "/controller", True),
        ("controller", "/ns/controller", False),
        ("/**", "/ns/deep/controller", True),
        ("/*/controller", "/ns/controller", True),
        ("/*/controller", "/a/b/controller", False),
        ("/**/controller", "/a/b/controller", True),
        ("/**/controller", "/controller", True),
        ("cont(", "/controller", False),  # not a pattern: applies to nothing
    ],
)
def test_rcl_applies_a_section_by_rclpys_rule(section, fqn, applies):
    assert rcl_applies(section, fqn) is applies


def _dump(node) -> dict:
    """What ``ros2 param dump`` writes for ``node``: ``/name: ros__parameters: {...}``."""
    values = {}
    for name in sorted(node._parameters):
        value = node.get_parameter(name).value
        values[name] = (
            list(value) if isinstance(value, list | tuple) or hasattr(value, "tolist") else value
        )
    return {node.get_fully_qualified_name(): {"ros__parameters": values}}


def test_a_dump_of_the_running_graph_feeds_back_into_graph(tmp_path):
    import yaml

    from shaped_control.nodes.graph import Graph

    args = ["--ros-args", "-p", "controller:kp:=300.0", "-p", "shaper:type:=zvd"]
    with Graph(args=args) as graph:
        dump = {}
        for node in (graph.trajectory, graph.shaper, graph.controller, graph.plant):
            dump.update(_dump(node))
        expected = graph.config.values
    assert "/controller" in dump and "use_sim_time" in dump["/controller"]["ros__parameters"]
    path = tmp_path / "dump.yaml"
    path.write_text(yaml.dump(dump, default_flow_style=False))  # as ros2 param dump writes it
    with Graph(args=["--ros-args", "--params-file", str(path)]) as again:
        assert again.config.values == expected
        assert again.controller.parameters.values["kp"] == 300.0


def test_a_section_close_to_a_node_of_the_package_is_warned_about(tmp_path, capfd):
    path = tmp_path / "typo.yaml"
    path.write_text(
        "controler:\n  ros__parameters: {kp: 300.0}\n"
        "planner:\n  ros__parameters: {speed: 1.0}\n"  # another package's node: silent
        "/ns/shapr:\n  ros__parameters: {zeta: 0.1}\n"
    )
    given = RosArguments.parse(["--params-file", str(path)]).node_values("controller")
    assert given == {}
    err = capfd.readouterr().err
    assert "warning: params section 'controler' applies to no node" in err
    assert "did you mean controller?" in err and "did you mean shaper?" in err
    assert "planner" not in err
