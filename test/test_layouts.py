"""The shipped layouts name only topics and fields that a recorded bag really has.

A short run of the graph is recorded (the ``graph`` executable, a process of its own) and
read with ``rosbags`` from the bag's own schemas. Every message path of the Foxglove layout
(plots, the user script's inputs and fields, the diagnostics panels) and every series of
the PlotJuggler layout (named as PlotJuggler's ROS 2 parsers name them) must resolve in
those schemas, and give a number in every recorded message of its topic. Renaming a topic
or a field, or a joint, makes this fail.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Nodetype

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
LAYOUTS = ROOT / "layouts"
FOXGLOVE = LAYOUTS / "shaped_control.foxglove.json"
PLOTJUGGLER = LAYOUTS / "shaped_control.plotjuggler.xml"
NUMERIC = {
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
}


class Bag:
    """A recorded bag as rosbags reads it: the schemas of its topics and their messages."""

    def __init__(self, path: Path) -> None:
        with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as reader:
            self.types = {c.topic: c.msgtype for c in reader.connections}
            self.fields = reader.typestore.fielddefs
            self.messages: dict[str, list[Any]] = {topic: [] for topic in self.types}
            for connection, _, data in reader.messages():
                self.messages[connection.topic].append(reader.deserialize(data, connection.msgtype))


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Bag:
    folder = tmp_path_factory.mktemp("layouts")
    params = folder / "run.yaml"
    trajectory = {
        "start_delay_s": 0.1,
        "ramp_s": 0.5,
        "wait_s": 1.0,
        "return_s": 0.5,
        "hold_s": 0.5,
    }
    sections = {"trajectory": trajectory, "plant": {"duration_s": 3.0}, "shaper": {"type": "zv"}}
    params.write_text(yaml.safe_dump({n: {"ros__parameters": v} for n, v in sections.items()}))
    command = [sys.executable, "-m", "shaped_control.nodes.graph", "--record", str(folder)]
    command += ["--ros-args", "-p", "recorder:run_name:=bag", "--params-file", str(params)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    recorded = Bag(folder / "bag")
    assert recorded.messages["/diagnostics"], "the run was too short for a diagnostics message"
    return recorded


# -- resolving a path in the schemas, and in the messages -----------------------------------


def _field(bag: Bag, type_name: str, name: str) -> tuple[Any, Any]:
    fields = dict(bag.fields[type_name][1])
    assert name in fields, f"{type_name} has no field {name!r}: it has {sorted(fields)}"
    return fields[name]


def resolve_fields(bag: Bag, topic: str, segments: list[tuple[str, int | None]]) -> None:
    """Walk ``segments`` (field, index) from ``topic``'s type: each must exist, the end a number."""
    assert topic in bag.types, f"topic {topic} is not in the bag: it has {sorted(bag.types)}"
    node: tuple[Any, Any] = (Nodetype.NAME, bag.types[topic])
    for name, index in segments:
        assert node[0] == Nodetype.NAME, f"{topic}: {name!r} follows a field that is no message"
        node = _field(bag, node[1], name)
        if index is not None:
            assert node[0] in (Nodetype.SEQUENCE, Nodetype.ARRAY), f"{topic}: {name} is no array"
            node = node[1][0]
    assert node[0] == Nodetype.BASE and node[1][0] in NUMERIC, f"{topic}: {segments} is no number"
    for message in bag.messages[topic]:
        value = message
        for name, index in segments:
            value = getattr(value, name)
            value = value if index is None else value[index]
        assert isinstance(float(value), float)
    assert bag.messages[topic], f"{topic} has no message in the bag"


def _segments(text: str, separator: str) -> list[tuple[str, int | None]]:
    found = []
    for part in text.split(separator):
        match = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", part)
        assert match, f"cannot read the path segment {part!r} of {text!r}"
        found.append((match[1], None if match[2] is None else int(match[2])))
    return found


# -- Foxglove ------------------------------------------------------------------------------


def foxglove_problems(layout: dict, bag: Bag) -> Iterator[str]:
    """Every path of the layout that does not resolve (empty: all do)."""
    scripts = {}  # output topic -> (inputs, the script's source)
    for script in layout["userNodes"].values():
        source = script["sourceCode"]
        inputs = json.loads(re.search(r"export const inputs = (\[.*?\]);", source)[1])
        output = re.search(r'export const output = "([^"]+)";', source)[1]
        scripts[output] = (inputs, source)
        for topic in inputs:
            for name in set(re.findall(r"event\.message\.(\w+)", source)):
                yield from _check(lambda t=topic, n=name: _field(bag, bag.types[t], n))
    for panel_id, config in layout["configById"].items():
        if panel_id.startswith("Plot!"):
            for path in config["paths"]:
                topic, _, fields = path["value"].partition(".")
                if topic in scripts:
                    yield from _check(lambda f=fields, s=scripts[topic][1]: _output_field(f, s))
                else:
                    segments = _segments(fields, ".")
                    yield from _check(lambda t=topic, s=segments: resolve_fields(bag, t, s))
        elif panel_id.startswith("Diagnostic"):
            yield from _check(lambda c=config: _diagnostics_panel(c, bag))
    assert any(p.startswith("Plot!") for p in layout["configById"]), "the layout has no plot"


def _output_field(field: str, source: str) -> None:
    output_type = re.search(r"type Output = \{(.*?)\};", source, re.S)[1]
    assert re.search(rf"\b{field}: number\b", output_type), f"the script gives no number {field}"


def _diagnostics_panel(config: dict, bag: Bag) -> None:
    topic = config["topicToRender"]
    assert bag.types.get(topic) == "diagnostic_msgs/msg/DiagnosticArray", topic
    statuses = {(s.hardware_id, s.name) for m in bag.messages[topic] for s in m.status}
    if "selectedName" in config:
        assert (config["selectedHardwareId"], config["selectedName"]) in statuses, statuses
    if config.get("hardwareIdFilter"):
        assert config["hardwareIdFilter"] in {hardware for hardware, _ in statuses}


def _check(check: Callable[[], object]) -> Iterator[str]:
    try:
        check()
    except (AssertionError, KeyError, TypeError) as problem:
        yield str(problem) or repr(problem)


def test_every_foxglove_path_is_in_the_bags_schemas(bag):
    layout = json.loads(FOXGLOVE.read_text())
    assert list(foxglove_problems(layout, bag)) == []
    plotted = {p["value"] for c in layout["configById"].values() for p in c.get("paths", [])}
    # the curves: raw and shaped reference, x1, x2, x2 - x1, the effort
    assert {
        "/reference/raw.points[0].positions[0]",
        "/reference/shaped.points[0].positions[0]",
        "/plant/truth.position[0]",
        "/plant/truth.position[1]",
        "/studio_script/deflection.x2_minus_x1",
        "/plant/effort.effort[0]",
    } <= plotted


def test_a_renamed_field_or_topic_is_caught(bag):
    text = FOXGLOVE.read_text()
    renames = (
        ("positions[0]", "position[0]"),  # a field of the references
        ("/plant/truth", "/plant/state"),  # a topic, in the plots and the script's inputs
        ("event.message.position", "event.message.positions"),  # a field the script reads
        ("controller: status", "controller"),  # a diagnostics status
    )
    for old, new in renames:
        assert old in text
        broken = json.loads(text.replace(old, new))
        assert list(foxglove_problems(broken, bag)), f"renaming {old} went unnoticed"
    broken = PLOTJUGGLER.read_text().replace("/plant/truth/m2/", "/plant/truth/m3/")
    assert list(plotjuggler_problems(ET.fromstring(broken), bag))


# -- PlotJuggler ---------------------------------------------------------------------------


def resolve_series(series: str, bag: Bag) -> None:
    """A series name as PlotJuggler's ROS 2 parsers make it, resolved in the bag."""
    topic = max((t for t in bag.types if series.startswith(t + "/")), key=len, default=None)
    assert topic is not None, f"{series} names no topic of the bag"
    rest = series[len(topic) + 1 :]
    type_name = bag.types[topic]
    if type_name == "sensor_msgs/msg/JointState":  # topic/<joint>/<position|velocity|effort>
        joint, _, field = rest.partition("/")
        for message in bag.messages[topic]:
            assert joint in message.name, f"{topic} has no joint {joint!r}"
            assert len(getattr(message, field)) == len(message.name), f"{topic}: no {field}"
    elif type_name == "diagnostic_msgs/msg/DiagnosticArray":  # topic/<hardware_id>/<name>/<key>
        hardware, name, key = rest.split("/", 2)
        keys = {
            k.key if key != "level" else "level"
            for m in bag.messages[topic]
            for s in m.status
            if (s.hardware_id, s.name) == (hardware, name)
            for k in s.values
        }
        assert key in keys, f"no diagnostics value {hardware}/{name}/{key}: {sorted(keys)}"
    else:
        resolve_fields(bag, topic, _segments(rest, "/"))


def plotjuggler_problems(root: ET.Element, bag: Bag) -> Iterator[str]:
    snippets = {s.get("name"): s for s in root.iter("snippet")}
    for snippet in snippets.values():
        sources = [snippet.findtext("linked_source")] + [
            v.text for v in snippet.find("additional_sources")
        ]
        for source in sources:
            yield from _check(lambda s=source: resolve_series(s, bag))
    curves = [curve.get("name") for curve in root.iter("curve")]
    assert curves, "the layout has no curve"
    for name in curves:
        if name not in snippets:
            yield from _check(lambda n=name: resolve_series(n, bag))
    for plugin in root.iter("plugin"):
        selected = plugin.find("selected_topics")
        if selected is not None:
            for topic in selected.get("value").split(";"):
                yield from _check(lambda t=topic: bag.types[t])


def test_every_plotjuggler_series_is_in_the_bags_schemas(bag):
    root = ET.parse(PLOTJUGGLER).getroot()
    assert list(plotjuggler_problems(root, bag)) == []
    curves = {curve.get("name") for curve in root.iter("curve")}
    assert {
        "/reference/raw/points[0]/positions[0]",
        "/reference/shaped/points[0]/positions[0]",
        "/plant/truth/m1/position",
        "/plant/truth/m2/position",
        "x2 - x1",
        "/plant/effort/m1/effort",
    } <= curves
    assert any(name.startswith("/diagnostics/") for name in curves)
