"""The composed graph under ``-r __ns:=/NS`` takes the sections rcl applies to /NS/<node>.

Its nodes are then ``/ns/controller`` and so on: ``ros2 param dump`` of that graph writes
``/ns/controller:`` sections, which must feed back; a ``controller:`` or ``/controller:``
section, which rcl applies to ``/controller`` only, must not set the node's kp (a hostile
rerun found it did, and that the dump was refused).
"""

from pathlib import Path

import pytest
import yaml

from shaped_control.config import RosArguments, in_namespace, resolve_ros_arguments
from shaped_control.core.errors import ConfigError


def write(path: Path, sections: dict) -> str:
    data = {name: {"ros__parameters": values} for name, values in sections.items()}
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return str(path)


def run(*ros: str):
    return resolve_ros_arguments(RosArguments.parse(list(ros)))


def test_a_dump_of_the_namespaced_graph_feeds_back(tmp_path):
    dump = write(tmp_path / "dump.yaml", {"/ns/controller": {"kp": 300.0}})
    config = run("--params-file", dump, "-r", "__ns:=/ns")
    assert config.values["controller"]["kp"] == 300.0
    with pytest.raises(ConfigError, match="section '/ns/controller' applies to no node"):
        run("--params-file", dump, "-r", "__ns:=/other")


@pytest.mark.parametrize("section", ["controller", "/controller"])
def test_a_section_rcl_applies_elsewhere_is_refused_not_applied(tmp_path, section):
    path = write(tmp_path / "p.yaml", {section: {"kp": 300.0}})
    with pytest.raises(ConfigError, match="applies to no node of the graph: under -r __ns:=/ns"):
        run("--params-file", path, "-r", "__ns:=/ns")
    assert run("--params-file", path).values["controller"]["kp"] == 300.0  # at /, it applies


def test_wildcards_apply_as_rcl_reads_them():
    placed = in_namespace(
        {
            "/**": {"ros__parameters": {"control_period_s": 0.001}},
            "/ns/*": {"ros__parameters": {"mode": "lockstep"}},
            "/**/shaper": {"ros__parameters": {"type": "zvd"}},
            "planner": {"ros__parameters": {"x": 1}},  # another package's node: left
        },
        "/ns",
    )
    assert placed["/**"] == {"ros__parameters": {"control_period_s": 0.001, "mode": "lockstep"}}
    assert placed["shaper"] == {"ros__parameters": {"type": "zvd"}}
    assert placed["planner"] == {"ros__parameters": {"x": 1}}


def test_a_node_prefixed_override_follows_the_same_rule():
    with pytest.raises(ConfigError, match="section 'controller' applies to no node"):
        run("-p", "controller:kp:=300.0", "-r", "__ns:=/ns")
    assert (
        run("-p", "/ns/controller:kp:=300.0", "-r", "__ns:=/ns").values["controller"]["kp"] == 300.0
    )
