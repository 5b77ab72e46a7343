"""The command line of the node executables: --help, argument checks and one-line errors.

Every executable (trajectory, shaper, controller, plant, recorder, graph, replay) answers
``-h``/``--help`` before ``--ros-args`` with what it does, its topics and its parameters,
without starting ROS. Arguments that are not ROS arguments and not the executable's own
are refused. Params files and ``-p`` are read by ``shaped_control.config`` before rcl sees
them, so that a missing file, a file that is not YAML or a section without
``ros__parameters`` gets a one-line ``error: ...`` (exit 2) instead of an rcl traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, NoReturn

from shaped_control import wire
from shaped_control.config import ros_arguments_outside, split_ros_args
from shaped_control.core.errors import ShapedControlError, one_line
from shaped_control.core.parameters import (
    WILDCARD,
    ParamSpec,
    graph_parameter_names,  # noqa: F401 (for the executables)
    node_parameters,
)
from shaped_control.startup import EXIT_USAGE


def report(error: object) -> int:
    """Print ``error: ...`` on one line to stderr; return the usage exit status.

    Any error is shown as a ShapedControlError is: one line, of bounded length.
    """
    print(f"error: {ShapedControlError(error)}", file=sys.stderr)
    return EXIT_USAGE


def rcl_message(error: BaseException) -> str:
    """The readable part of an rcl error (without the C source locations)."""
    text = one_line(error)
    return text.split(", at /", 1)[0]


# -- help ---------------------------------------------------------------------------------

#: A command line to start from, per executable (run from the repository's root; an
#: install has the files under share/shaped_control/).
EXAMPLES = {
    "trajectory": "trajectory --ros-args --params-file config/pid_zv.yaml\n"
    "  ros2 service call /trajectory/move std_srvs/srv/Trigger   # move again",
    "shaper": "shaper --ros-args --params-file config/pid_zv.yaml\n"
    "  ros2 param set /shaper type zvd   # at runtime",
    "controller": "controller --ros-args --params-file config/pid_zv.yaml\n"
    "  ros2 param set /controller kp 300   # at runtime",
    "plant": "plant --ros-args --params-file config/pid_zv.yaml -p plant:duration_s:=20.0",
    "graph": "graph --keep-running --live --wait-for-client --ros-args "
    "--params-file config/pid_zv.yaml\n"
    "  graph --record runs --ros-args --params-file config/smc_zvd.yaml -p controller:kp:=300",
    "recorder": "recorder --ros-args -p output_dir:=runs -p compression:=zstd",
    "replay": "replay runs/run_20260101_120000 --rate 0.5 --clock",
    "live": "live --port 8765   # then: graph --keep-running, in another terminal",
    "mujoco_plant": "mujoco_plant --ros-args -p model:=crane -p duration_s:=10.0",
    "command_shaper": "command_shaper --ros-args --params-file config/robots/arm_jtc.yaml",
}


@dataclass(frozen=True)
class Topic:
    """One topic of a node: name, message type and what the node does with it."""

    name: str
    type_name: str
    note: str = ""


def topic(name: str, note: str = "") -> Topic:
    """The topic ``name`` of the graph, its type from the wire contract."""
    return Topic(name, wire.TOPIC_TYPES[name], note)


@dataclass(frozen=True)
class Usage:
    """What ``--help`` says about an executable."""

    prog: str
    doc: str
    publishes: tuple[Topic, ...] = ()
    subscribes: tuple[Topic, ...] = ()
    parameters: str = ""  # the parameters section, formatted
    parameter_names: tuple[str, ...] = ()  # what the executable's node declares


def _default_text(value: Any) -> str:
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{v!r}" for v in value) + "]"
    return repr(value) if isinstance(value, str) else str(value)


def describe_parameters(specs: Iterable[ParamSpec], prefix: str = "") -> str:
    """One entry per parameter: name, default, unit, range, runtime change, meaning."""
    lines = []
    for spec in specs:
        unit = f" {spec.unit}" if spec.unit else ""
        valid = spec.range_text
        change = "read-only" if spec.read_only else "settable at runtime"
        facts = ", ".join(part for part in (valid, change) if part)
        lines.append(f"  {prefix}{spec.name} = {_default_text(spec.default)}{unit}  ({facts})")
        lines.append(f"      {spec.description}")
    return "\n".join(lines)


def node_usage(
    role: str, doc: str, publishes: Sequence[Topic], subscribes: Sequence[Topic]
) -> Usage:
    """The usage of one loop node, its parameters from the parameter table."""
    header = (
        f"parameters (--ros-args -p name:=value, or --params-file FILE with a '{role}:' "
        f"and a '{WILDCARD}:' section):"
    )
    text = header + "\n" + describe_parameters(node_parameters(role))
    names = tuple(sorted(spec.name for spec in node_parameters(role)))
    return Usage(role, doc, tuple(publishes), tuple(subscribes), text, names)


def _topics_text(title: str, topics: Sequence[Topic]) -> str:
    if not topics:
        return ""
    width = max(len(t.name) for t in topics)
    lines = [f"{title}:"]
    for topic in topics:
        note = f"  {topic.note}" if topic.note else ""
        lines.append(f"  {topic.name:<{width}}  {topic.type_name}{note}")
    return "\n".join(lines)


def epilog(usage: Usage) -> str:
    """Topics, parameters and an example, for the end of ``--help``."""
    example = EXAMPLES.get(usage.prog, "")
    parts = [
        _topics_text("publishes", usage.publishes),
        _topics_text("subscribes", usage.subscribes),
        usage.parameters,
        f"Example:\n  {example}" if example else "",
    ]
    return "\n\n".join(part for part in parts if part)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line, ``error: ...``, exit status 2."""

    def error(self, message: str) -> NoReturn:
        report(f"{message} (see {self.prog} --help)")
        sys.exit(EXIT_USAGE)


def make_parser(usage: Usage) -> argparse.ArgumentParser:
    """An argument parser with the executable's help; add its own options to it."""
    return _Parser(
        prog=usage.prog,
        usage=f"{usage.prog} [-h] [options] [--ros-args ROS_ARGS ...]",
        description=usage.doc.strip(),
        epilog=epilog(usage),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def parse_command_line(
    argv: Sequence[str], usage: Usage, parser: argparse.ArgumentParser | None = None
) -> tuple[argparse.Namespace, list[str]]:
    """Parse ``argv`` (program name first): the program's options and the ROS arguments.

    ``--help`` prints the help and exits 0; an unknown argument exits 2 with one line.
    """
    own, ros = split_ros_args(list(argv)[1:])
    parser = parser or make_parser(usage)
    if misplaced := ros_arguments_outside(own):
        parser.error(misplaced)
    options = parser.parse_args(own)
    return options, ros
