"""A run's configuration, read once at the edge with the YAML rules ROS uses; no ROS import.

Every entry point reads its parameters here: ``shaped-control simulate`` and ``run``
(``--params-file`` and ``-p node.name=value``), the composed ``graph`` and each node
executable (``--ros-args --params-file FILE -p [node:]name:=value``). Files are merged in
order and overrides go on top, as rcl does; the parameter table then validates the whole
set once (``resolve_run``), and the resolved values are what the nodes are given, so the
simulator, the graph and a single node can never read one file two ways.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import yaml

from shaped_control.core.errors import ConfigError
from shaped_control.core.parameters import PARAMETERS, WILDCARD, NodeValues, resolve
from shaped_control.core.scenario import Scenario

#: The key of a node's parameters in a params-file section.
ROS_PARAMETERS = "ros__parameters"
ROS_ARGS = "--ros-args"
PARAMS_FILE_FLAGS = ("--params-file",)
PARAM_FLAGS = ("-p", "--param")
#: Parameters every node declares: ``-p mode=realtime`` needs no node name.
SHARED_NAMES = frozenset(spec.name for spec in PARAMETERS if spec.shared)

PathLike = str | os.PathLike[str]


# -- YAML as ROS reads it -----------------------------------------------------------------


def _ros_loader() -> type:
    """A SafeLoader that reads 1e5 and 1.5e-3 as floats, as ROS's own YAML parser does.

    PyYAML follows YAML 1.1, where a float needs a dot (``1e5`` would be the string
    "1e5"); rcl's parser (libyaml with YAML 1.2 rules) takes both forms as doubles, so a
    scenario file must mean the same thing to the simulator and to the nodes.
    """

    class Loader(yaml.SafeLoader):
        pass

    Loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(
            r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
            |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
            |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
            |[-+]?\.(?:inf|Inf|INF)
            |\.(?:nan|NaN|NAN))$""",
            re.VERBOSE,
        ),
        list("-+0123456789."),
    )
    return Loader


_LOADER = _ros_loader()


def parse_yaml(text: str) -> Any:
    """Parse YAML text with ROS's number rules (see ``_ros_loader``)."""
    return yaml.load(text, Loader=_LOADER)  # a SafeLoader: no objects


def parse_value(raw: str) -> Any:
    """One override value as ROS reads it (``1e1`` is 10.0, ``zv`` a string, ``[1, 2]`` a list)."""
    try:
        return parse_yaml(raw)
    except yaml.YAMLError:
        return raw


def load_params_file(path: PathLike) -> dict[str, Any]:
    """Read a ROS 2 params file (YAML) into a mapping, with readable errors."""
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"params file {str(file)!r} cannot be read: {error.strerror}") from None
    try:
        data = parse_yaml(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"params file {str(file)!r} is not valid YAML: {error}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"params file {str(file)!r} must map node names to sections")
    return data


def check_params_file(path: PathLike) -> dict[str, Any]:
    """Read a params file and check its layout as rcl wants it; raise ConfigError if bad.

    Every section is ``node: ros__parameters: {...}`` (or nested namespaces that lead to
    ``ros__parameters``).
    """
    sections = load_params_file(path)
    for key, section in sections.items():
        _check_section(str(path), str(key), section)
    return sections


def _check_section(path: str, where: str, section: Any) -> None:
    expected = f"expected {where}: {ROS_PARAMETERS}: {{name: value, ...}}"
    if not isinstance(section, Mapping) or not section:
        raise ConfigError(
            f"params file {path!r}: section {where!r} has no '{ROS_PARAMETERS}' mapping: {expected}"
        )
    if ROS_PARAMETERS in section:
        values = section[ROS_PARAMETERS]
        if values is not None and not isinstance(values, Mapping):
            raise ConfigError(
                f"params file {path!r}: '{ROS_PARAMETERS}' of section {where!r} is not a mapping "
                f"of names to values: {expected}"
            )
        return
    for key, value in section.items():
        if not isinstance(value, Mapping):
            raise ConfigError(
                f"params file {path!r}: section {where!r} has {key!r} outside "
                f"'{ROS_PARAMETERS}': {expected}"
            )
        _check_section(path, f"{where}/{key}", value)


def section_values(sections: Mapping[str, Any], section: str) -> dict[str, Any]:
    """The ``ros__parameters`` of one section of a params-file mapping ({} if none)."""
    values = sections.get(section)
    inner = values.get(ROS_PARAMETERS) if isinstance(values, Mapping) else None
    return dict(inner) if isinstance(inner, Mapping) else {}


def given_to(sections: Mapping[str, Any], node: str) -> dict[str, Any]:
    """The values a merged mapping gives the node named ``node``: ``/**``, then its own."""
    return {
        **section_values(sections, WILDCARD),
        **section_values(sections, node),
        **section_values(sections, f"/{node}"),
    }


# -- scenario files -----------------------------------------------------------------------


def config_dir() -> Path:
    """The scenario files: the repository's config/ or the installed share/ copy."""
    here = Path(__file__).resolve().parent.parent / "config"
    if here.is_dir():
        return here
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("shaped_control")) / "config"


def scenario_names() -> list[str]:
    """Names of the scenario files shipped in config/."""
    return sorted(p.stem for p in config_dir().glob("*.yaml"))


def scenario_path(name_or_path: str) -> Path:
    """The params file of a scenario name (``pid_zv``) or path; raise ConfigError if neither."""
    path = Path(name_or_path)
    if path.suffix in {".yaml", ".yml"} or path.exists():
        return path
    candidate = config_dir() / f"{name_or_path}.yaml"
    if not candidate.exists():
        raise ConfigError(
            f"scenario {name_or_path!r} is neither a file nor a known scenario: expected one of "
            + ", ".join(scenario_names())
        )
    return candidate


# -- overrides ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Override:
    """One value set on top of the params files: section (a node or ``/**``), name, value."""

    section: str
    name: str
    value: Any


def cli_override(text: str) -> Override:
    """``node.name=value`` (the CLI's ``-p``); a shared parameter may omit the node.

    A parameter every node shares (``mode``, ``control_period_s``) given without a node
    goes to the ``/**`` section.
    """
    key, sep, raw = text.partition("=")
    node, dot, name = key.rpartition(".")
    if not dot and name in SHARED_NAMES:
        node, dot = WILDCARD, "."
    if not sep or not dot or not node or not name:
        raise ConfigError(
            f"-p {text!r} is not of the form node.name=value (e.g. controller.kp=200, "
            "or mode=realtime for a parameter every node shares)"
        )
    return Override(node, name, parse_value(raw))


def ros_override(text: str) -> Override:
    """``[node:]name:=value`` (rcl's ``-p``); without a node it applies to every node."""
    key, sep, raw = text.partition(":=")
    if not sep:
        raise ConfigError(f"-p {text!r} is not of the form name:=value (e.g. -p kp:=200)")
    node, colon, name = key.rpartition(":")
    return Override(node if colon else WILDCARD, name, parse_value(raw))


def merge_sections(
    files: Iterable[Mapping[str, Any]], overrides: Iterable[Override] = ()
) -> dict[str, Any]:
    """Params-file mappings merged in order, then ``overrides`` on top (rcl's order).

    A section that is not in the ``ros__parameters`` layout is kept as it is, for
    ``parameters.resolve`` to say what is wrong with it.
    """
    merged: dict[str, Any] = {}

    def put(section: str, given: Mapping[str, Any]) -> None:
        current = merged.get(section)
        if not (isinstance(current, Mapping) and ROS_PARAMETERS in current):
            current = merged[section] = {ROS_PARAMETERS: {}}
        current[ROS_PARAMETERS].update(given)

    for sections in files:
        for key, section in sections.items():
            if isinstance(section, Mapping) and ROS_PARAMETERS in section:
                put(str(key), section[ROS_PARAMETERS] or {})
            else:
                merged[str(key)] = section
    for override in overrides:
        put(override.section, {override.name: override.value})
    return merged


# -- ROS arguments ------------------------------------------------------------------------


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """Split arguments (without the program name) into the program's own and the ROS ones.

    ROS arguments run from ``--ros-args`` to a lone ``--`` or the end, as rcl reads them.
    """
    own: list[str] = []
    ros: list[str] = []
    inside = False
    for token in argv:
        if token == ROS_ARGS:
            inside = True
        elif inside and token == "--":
            inside = False
        elif inside:
            ros.append(token)
        else:
            own.append(token)
    return own, ros


def _values_after(ros: Sequence[str], flags: Sequence[str]) -> list[str]:
    return [ros[i + 1] for i, token in enumerate(ros[:-1]) if token in flags]


@dataclass(frozen=True)
class RosArguments:
    """The params files (read and checked) and ``-p`` overrides among a program's ROS arguments."""

    files: tuple[tuple[str, dict[str, Any]], ...]  # (path, sections), in order
    overrides: tuple[Override, ...]

    @classmethod
    def parse(cls, ros: Sequence[str]) -> RosArguments:
        """Read ``--params-file`` and ``-p`` of ``ros``; raise ConfigError for a bad one."""
        files = tuple(
            (path, check_params_file(path)) for path in _values_after(ros, PARAMS_FILE_FLAGS)
        )
        overrides = tuple(ros_override(text) for text in _values_after(ros, PARAM_FLAGS))
        return cls(files, overrides)

    @property
    def sections(self) -> dict[str, Any]:
        """Every file merged in order, with the overrides on top."""
        return merge_sections((sections for _, sections in self.files), self.overrides)

    def wildcard_names(self) -> set[str]:
        """Parameter names that wildcard sections (``/**``, ``/*/name``) or ``-p name:=`` set."""
        names = {o.name for o in self.overrides if o.section == WILDCARD}
        for _, sections in self.files:
            for key in sections:
                if "*" in str(key):
                    names.update(str(name) for name in section_values(sections, key))
        return names

    def node_values(self, node: str) -> dict[str, Any]:
        """The values given to the node named ``node`` (see ``given_to``)."""
        return given_to(self.sections, node)


# -- the resolved run ---------------------------------------------------------------------


@dataclass(frozen=True)
class RunConfig:
    """A run's parameters, merged and validated once: what every node is given."""

    sections: dict[str, Any]  # the merged params-file layout (recorder section included)
    values: dict[str, NodeValues]  # validated values of each loop node

    @cached_property
    def scenario(self) -> Scenario:
        """The run as the core sees it (ends, limits, time model)."""
        return Scenario.from_values(self.values)

    def node_values(self, node: str) -> dict[str, Any]:
        """The values given to a node the table lacks (the recorder), see ``given_to``."""
        return given_to(self.sections, node)


def resolve_run(
    params_files: Sequence[PathLike] = (),
    overrides: Sequence[Override] = (),
    values: Mapping[str, Mapping[str, Any]] | None = None,
) -> RunConfig:
    """Merge params files (in order), ``overrides`` and ``values`` on top, and validate them.

    ``values`` is ``{section: {name: value}}`` (``/**`` for every node). An unknown section
    (``controler:``), parameter (``wn_rads:``) or bad value raises ConfigError instead of
    being ignored by rcl and running the default.
    """
    files = [(os.fspath(path), check_params_file(path)) for path in params_files]
    return _resolve(files, overrides, values)


def resolve_ros_arguments(
    arguments: RosArguments, values: Mapping[str, Mapping[str, Any]] | None = None
) -> RunConfig:
    """The run that a program's ROS arguments (files, then ``-p``) and ``values`` describe."""
    return _resolve(arguments.files, arguments.overrides, values)


def _resolve(
    files: Sequence[tuple[str, dict[str, Any]]],
    overrides: Sequence[Override],
    values: Mapping[str, Mapping[str, Any]] | None,
) -> RunConfig:
    """Validate each file alone (so an error names its file), then the merged whole."""
    for path, sections in files:
        try:
            resolve(sections)
        except ConfigError as error:
            raise ConfigError(f"params file {path!r}: {error}") from None
    given = [Override(s, n, v) for s, named in (values or {}).items() for n, v in named.items()]
    merged = merge_sections((sections for _, sections in files), [*overrides, *given])
    return RunConfig(merged, resolve(merged))
