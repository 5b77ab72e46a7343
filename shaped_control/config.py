"""A run's configuration, read once at the edge with the YAML rules ROS uses; no ROS import.

Every entry point reads its parameters here: ``shaped-control simulate`` and ``run``
(``--params-file`` and ``-p node.name=value``), the composed ``graph`` and each node
executable (``--ros-args --params-file FILE -p [node:]name:=value``). Files are merged in
order and overrides go on top, as rcl does; the parameter table then validates the whole
set once (``resolve_run``), and the resolved values are what the nodes are given, so the
simulator, the graph and a single node can never read one file two ways.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import yaml

from shaped_control.core.errors import ConfigError, clip, shown
from shaped_control.core.parameters import (
    NODES,
    OTHER_SECTIONS,
    PARAMETERS,
    ROS_PARAMETERS,
    WILDCARD,
    NodeValues,
    Strictness,
    check_ros_native,
    resolve,
    ros_parameters,
)
from shaped_control.core.scenario import Scenario

ROS_ARGS = "--ros-args"
PARAMS_FILE_FLAGS = ("--params-file",)
PARAM_FLAGS = ("-p", "--param")
REMAP_FLAGS = ("-r", "--remap")
#: The nodes of this package a params-file section may be meant for: a section whose name
#: is close to one of them, but is none of them, gets a "did you mean" warning.
PACKAGE_NODES = (*NODES, *sorted(OTHER_SECTIONS))
_NAMES = frozenset(spec.name for spec in PARAMETERS)
#: How close (difflib's ratio) a section's name must be to a node's to be taken as a typo.
TYPO_RATIO = 0.8
#: Parameters every node declares: ``-p mode=realtime`` needs no node name.
SHARED_NAMES = frozenset(spec.name for spec in PARAMETERS if spec.shared)

PathLike = str | os.PathLike[str]


# -- YAML as ROS reads it -----------------------------------------------------------------
#
# rcl reads a params file with its own event parser (rcl_yaml_param_parser), not with YAML's
# schema: scalars are typed by its rules (``y``/``on`` are true, ``010`` is 8, ``1e5`` a
# double, ``null`` the string "null"), lists must hold one type, aliases are an error, an
# empty value (``kp:`` or a null ``ros__parameters:``) is an error, a mapping inside
# ``ros__parameters`` is a parameter namespace (``pid: {kp: 1}`` sets ``pid.kp``), and a
# repeated key is applied twice. This reader follows those rules on PyYAML's events and
# refuses what rcl would read otherwise (tags, anchors, repeated keys, more than one
# document), so the simulator, the graph and each node read a file one way. One exception:
# rcl reads ``[]`` as no value (the parameter is left unset), where ``ros2 param dump``
# writes it for an empty array; it is read as the empty list, for the table to check, so
# that a dump of the running graph feeds back into it.

#: Largest params file read (bytes): a bigger one, or a device like /dev/zero, is refused.
MAX_FILE_BYTES = 16 * 2**20
#: Longest path of a params file shown in a message.
PATH_CHARS = 200
#: Deepest nesting of mappings (node and parameter namespaces) in a params file.
MAX_DEPTH = 32
#: rcl's spellings of true and false (plain scalars only).
_TRUE = frozenset(["Y", "y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"])
_FALSE = frozenset(["N", "n", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"])
_INT = re.compile(r"\s*[+-]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")
_DECIMAL = re.compile(r"\s*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_HEX_FLOAT = re.compile(
    r"\s*[+-]?0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?"
)
_WORD_FLOAT = re.compile(r"\s*[+-]?(?:inf|infinity|nan(?:\([0-9A-Za-z_]*\))?)", re.IGNORECASE)
_YAML_INF = frozenset(f"{sign}.{word}" for sign in ("", "+", "-") for word in ("inf", "Inf", "INF"))
_YAML_NAN = frozenset({".nan", ".NaN", ".NAN"})
_INT64 = (-(2**63), 2**63 - 1)
#: A parameter value: what rcl's parser can produce.
Scalar = bool | int | float | str


def ros_scalar(text: str, quoted: bool) -> Scalar:
    """A scalar typed as rcl types it (its ``get_value``): bool, int, float or str.

    Quoted scalars are strings; plain ones are tried as bool, then as C's strtol (base 0:
    ``0x1f``, ``010`` octal) within int64, then as strtod (``1e5``, ``.5``, ``inf``, hex
    floats; out of range is no double), then they are strings.
    """
    if quoted:
        return text
    if text in _TRUE or text in _FALSE:
        return text in _TRUE
    if _INT.fullmatch(text):
        body = text.strip()
        digits = body.lstrip("+-")
        base = (
            16 if digits[:2] in ("0x", "0X") else 8 if len(digits) > 1 and digits[0] == "0" else 10
        )
        number = int(digits[2:] if base == 16 else digits, base) * (-1 if body[0] == "-" else 1)
        if _INT64[0] <= number <= _INT64[1]:
            return number
    if text in _YAML_NAN:
        return math.nan
    if text in _YAML_INF:
        return -math.inf if text.startswith("-") else math.inf
    number = _strtod(text)
    return text if number is None else number


def _strtod(text: str) -> float | None:
    """C's strtod of all of ``text``; None if it stops early or is out of range (ERANGE)."""
    try:
        if _DECIMAL.fullmatch(text):
            number = float(text)
            mantissa = re.split("[eE]", text)[0]
            underflow = number == 0.0 and re.search("[1-9]", mantissa) is not None
            return None if math.isinf(number) or underflow else number
        if _HEX_FLOAT.fullmatch(text):
            return float.fromhex(text.strip())
    except OverflowError:
        return None
    if _WORD_FLOAT.fullmatch(text):
        word = re.sub(r"\(.*\)", "", text.strip().lower())
        return float(word.replace("infinity", "inf"))
    return None


class _RefusedError(Exception):
    """A construct rcl would read otherwise: message, and the 0-based line of the event."""

    def __init__(self, message: str, line: int) -> None:
        super().__init__(message)
        self.line = line


def _key_text(key: Any) -> str:
    return clip(key) if isinstance(key, str) else shown(key)


class _Builder:
    """Builds the value of a YAML text from its events with rcl's rules (see above)."""

    def __init__(self) -> None:
        self.root: Any = None
        self.stack: list[tuple[dict[str, Any] | list[Scalar], list[Any]]] = []
        # for a mapping frame: [pending key or None, {key: line}]; for a list: [line]

    def feed(self, event: yaml.Event) -> None:
        line = event.start_mark.line if event.start_mark else 0
        if isinstance(event, yaml.AliasEvent):
            raise _RefusedError(
                "uses an alias (*name): ROS's parser does not support aliases", line
            )
        if isinstance(event, yaml.NodeEvent) and event.anchor is not None:
            raise _RefusedError(
                f"has an anchor (&{clip(event.anchor)}): ROS's parser has no aliases", line
            )
        tag = getattr(event, "tag", None)
        if isinstance(event, yaml.NodeEvent) and tag not in (None, "!"):
            raise _RefusedError(f"has a tag ({clip(tag)}): ROS's parser ignores tags", line)
        if isinstance(event, yaml.ScalarEvent):
            self._scalar(event, line)
        elif isinstance(event, yaml.MappingStartEvent):
            self._open({}, line)
        elif isinstance(event, yaml.SequenceStartEvent):
            self._open([], line)
        elif isinstance(event, yaml.MappingEndEvent | yaml.SequenceEndEvent):
            value, _ = self.stack.pop()
            self._put(value, line)  # [] (rcl: no value) is the empty list, as dumps mean it

    def _path(self) -> str:
        """`` 'controller/ros__parameters/kp'``: where the event is ('' at the top)."""
        keys = [info[0] for value, info in self.stack if isinstance(value, dict)]
        path = "/".join(_key_text(k) for k in keys if k is not None)
        return f" '{path}'" if path else ""

    def _open(self, value: dict[str, Any] | list[Scalar], line: int) -> None:
        top = self.stack[-1][0] if self.stack else None
        if isinstance(top, list):
            kind = "a list" if isinstance(value, list) else "a mapping"
            raise _RefusedError(
                f"has {kind} inside the list{self._path()}: ROS takes lists of numbers, "
                "booleans or strings",
                line,
            )
        if isinstance(top, dict) and self.stack[-1][1][0] is None:
            raise _RefusedError("has a mapping or a list as a key: keys are names", line)
        if len(self.stack) >= MAX_DEPTH:
            raise _RefusedError(f"nests deeper than {MAX_DEPTH} levels", line)
        self.stack.append((value, [None, {}] if isinstance(value, dict) else [line]))

    def _scalar(self, event: yaml.ScalarEvent, line: int) -> None:
        quoted = event.style in ("'", '"')
        top = self.stack[-1] if self.stack else None
        if top is not None and isinstance(top[0], dict) and top[1][0] is None:
            key, seen = event.value, top[1][1]
            if not key:
                raise _RefusedError("has an empty key", line)
            if key in seen:
                raise _RefusedError(
                    f"repeats the key {clip(key)!r} (first at line {seen[key] + 1})"
                    f"{' in' + self._path() if len(self.stack) > 1 else ' at the top level'}: "
                    "ROS would apply both copies, read here as one; merge them",
                    line,
                )
            seen[key] = line
            top[1][0] = key
            return
        if not event.value and not quoted:
            raise _RefusedError(
                f"gives{self._path()} no value: ROS refuses an empty value (write {{}} for "
                "no parameters, '' for an empty string)",
                line,
            )
        value = ros_scalar(event.value, quoted)
        if top is not None and isinstance(top[0], list) and top[0]:
            first = top[0][0]
            if type(first) is not type(value):
                raise _RefusedError(
                    f"mixes {type(first).__name__} and {type(value).__name__} in the list"
                    f"{self._path()} ({shown(value)}): ROS wants one type per list "
                    "(write 2.0, not 2, among floats)",
                    line,
                )
        self._put(value, line)

    def _put(self, value: Any, line: int) -> None:
        if not self.stack:
            self.root = value
            return
        top, info = self.stack[-1]
        if isinstance(top, list):
            top.append(value)
        else:
            top[info[0]] = value
            info[0] = None


def _yaml_problem(error: yaml.YAMLError) -> str:
    """One line for a YAML syntax error: what and where (1-based line and column)."""
    if isinstance(error, yaml.MarkedYAMLError) and error.problem:
        mark = error.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        context = f" ({error.context})" if error.context else ""
        return clip(f"{error.problem}{context}{where}", 200)
    return clip(error, 200)


def parse_ros_yaml(text: str) -> Any:
    """The value of YAML ``text`` read with rcl's rules; raise ConfigError naming the line.

    Raises ConfigError for a syntax error and for what rcl would read otherwise: aliases,
    anchors, tags, repeated keys, lists of mixed type or inside lists, empty values,
    nesting deeper than MAX_DEPTH, more than one document.
    """
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    builder = _Builder()
    documents = 0
    try:
        for event in yaml.parse(text, Loader=loader):
            if isinstance(event, yaml.DocumentStartEvent):
                documents += 1
                if documents > 1:
                    raise _RefusedError("holds more than one YAML document", event.start_mark.line)
            builder.feed(event)
    except yaml.YAMLError as error:
        raise ConfigError(f"is not valid YAML: {_yaml_problem(error)}") from None
    except _RefusedError as refused:
        raise ConfigError(f"{refused} (line {refused.line + 1})") from None
    return builder.root


def parse_value(raw: str) -> Any:
    """One ``-p`` value as rcl reads it (``1e1`` is 10.0, ``zv`` a string, ``[1, 2]`` a list).

    Raises ConfigError for what rcl refuses: an empty value, a mapping, a mixed list.
    """
    try:
        value = parse_ros_yaml(raw)
    except ConfigError as error:
        raise ConfigError(f"the value {shown(raw)} {error}") from None
    if value is None:
        raise ConfigError(
            "gives no value: ROS refuses an empty value (write '' for an empty string)"
        )
    if isinstance(value, dict):
        raise ConfigError(f"the value {shown(raw)} is a mapping: expected a value or a list")
    return value


def load_params_file(path: PathLike) -> dict[str, Any]:
    """Read a ROS 2 params file (UTF-8 YAML) with rcl's rules into a mapping; ConfigError if bad."""
    file = Path(path)
    where = f"params file {clip(str(file), PATH_CHARS)!r}"
    try:
        with file.open("rb") as stream:
            data = stream.read(MAX_FILE_BYTES + 1)
    except OSError as error:
        raise ConfigError(f"{where} cannot be read: {error.strerror}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(
            f"{where} is larger than {MAX_FILE_BYTES // 2**20} MiB: not a params file"
        )
    try:
        text = data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as error:
        raise ConfigError(
            f"{where} is not UTF-8 text (byte 0x{data[error.start]:02x} at offset "
            f"{error.start}): save it as UTF-8 YAML"
        ) from None
    try:
        sections = parse_ros_yaml(text)
    except ConfigError as error:
        raise ConfigError(f"{where} {error}") from None
    if sections is None:
        return {}
    if not isinstance(sections, dict):
        raise ConfigError(f"{where} must map node names to sections, not hold {shown(sections)}")
    return sections


class _ParamsDumper(yaml.SafeDumper):
    """Block mappings and flow lists (``[6.6, 7.1]``), as the package's scenario files are."""

    def represent_list(self, data: list[Any]) -> yaml.Node:
        """A list as a flow sequence."""
        return self.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)


_ParamsDumper.add_representer(list, _ParamsDumper.represent_list)


def _plain(value: Any) -> Any:
    """``value`` in the types YAML writes: a tuple as a list, numpy numbers as Python's."""
    if isinstance(value, Mapping):
        return {str(key): _plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(item) for item in value]
    if isinstance(value, bool | str) or value is None:
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value)
    return value


def params_file_text(sections: Mapping[str, Any], comment: str = "") -> str:
    """The one writer of params files: ``sections`` as YAML, each line of ``comment`` first.

    ``sections`` has the layout of a file (``{node: {ros__parameters: {...}}}``); floats are
    written exactly, so the file reads back to the same values (``load_params_file``).
    """
    header = "".join(f"# {line}\n" for line in comment.splitlines())
    return header + yaml.dump(_plain(sections), Dumper=_ParamsDumper, sort_keys=False)


def check_params_file(path: PathLike) -> dict[str, Any]:
    """Read a params file and check its layout as rcl wants it; raise ConfigError if bad.

    Every section is ``node: ros__parameters: {...}`` (or nested namespaces that lead to
    ``ros__parameters``); parameter namespaces are flattened to dotted names, as rcl does;
    a node may have one section (``controller`` and ``/controller`` are one node), and
    ROS's own parameters (``use_sim_time``) must have their type.
    """
    sections = load_params_file(path)
    where = f"params file {clip(str(path), PATH_CHARS)!r}"
    for key in sections:
        if key.startswith("/") and key != WILDCARD and key[1:] in sections:
            raise ConfigError(
                f"{where}: sections {clip(key[1:])!r} and {clip(key)!r} configure one node: "
                "merge them"
            )
    return {
        section_name(str(key)): _check_section(where, str(key), section)
        for key, section in sections.items()
    }


def section_name(key: str) -> str:
    """A section's name as one node is named: ``/controller`` is ``controller``.

    rcl (rclpy) puts a ``/`` before every section name that lacks one, so the two forms
    configure one node; ``ros2 param dump`` writes the first. Wildcards and namespaced
    names are kept as they are.
    """
    rest = key[1:]
    return rest if key.startswith("/") and rest and "/" not in rest and "*" not in rest else key


def _check_section(where: str, name: str, section: Any) -> dict[str, Any]:
    """``section`` (of node or namespace ``name``) checked, its parameters flattened."""
    values = ros_parameters(section, name, Strictness.RCL, where)
    if values is not None:
        flat = _flatten(where, name, values)
        for parameter, value in flat.items():
            check_ros_native(f"{where}: {clip(name)}.", parameter, value)
        return {ROS_PARAMETERS: flat}
    expected = f"expected {clip(name)}: {ROS_PARAMETERS}: {{name: value, ...}}"
    checked = {}
    for key, value in section.items():
        if key.startswith(ROS_PARAMETERS):
            raise ConfigError(f"{where}: section {clip(name)!r} has {clip(key)!r}: {expected}")
        if not isinstance(value, Mapping):
            raise ConfigError(
                f"{where}: section {clip(name)!r} has {clip(key)!r} outside "
                f"'{ROS_PARAMETERS}': {expected}"
            )
        checked[key] = _check_section(where, f"{name}/{key}", value)
    return checked


def _flatten(where: str, node: str, values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Parameter namespaces as rcl reads them: ``{pid: {kp: 1}}`` is ``{"pid.kp": 1}``."""
    flat: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        inner = (
            _flatten(where, node, value, f"{name}.")
            if isinstance(value, Mapping)
            else {name: value}
        )
        for full, item in inner.items():
            if full in flat:
                raise ConfigError(
                    f"{where}: section {clip(node)!r} sets {clip(full)!r} twice (a dotted name "
                    "and a namespace): ROS would apply both"
                )
            flat[full] = item
    return flat


def section_values(sections: Mapping[str, Any], section: str) -> dict[str, Any]:
    """The ``ros__parameters`` of one section of a params-file mapping ({} if none)."""
    values = ros_parameters(sections.get(section), section, Strictness.LENIENT)
    return {} if values is None else values


def given_to(sections: Mapping[str, Any], node: str) -> dict[str, Any]:
    """The values a merged mapping gives the node named ``node``: ``/**``, then its own."""
    return {**section_values(sections, WILDCARD), **section_values(sections, node)}


def rcl_applies(section: str, fqn: str) -> bool:
    """Whether rcl applies params-file section ``section`` to the node named ``fqn``.

    rclpy's rule (``_populate_node_parameters_from_rcl_params``): a ``/`` is put before a
    name that lacks one, then ``/*`` stands for one path segment (a word), so ``/**``
    for any number of them, and the whole fully qualified name must match.
    """
    name = section if section.startswith("/") else "/" + section
    try:
        return re.fullmatch(name.replace("/*", r"(/\w+)"), fqn) is not None
    except re.error:  # not a pattern rcl could match either
        return False


def node_fqn(name: str, remaps: Sequence[str]) -> str:
    """The fully qualified name of node ``name`` (in ``/``) after rcl's remap rules.

    ``[node:]__node:=new`` (or ``__name``) renames it, ``[node:]__ns:=/ns`` moves it; a rule
    with a node prefix applies only to the node of that name; the first rule of each kind
    that applies wins, as in rcl's ``rcl_remap_node_name`` and ``rcl_remap_node_namespace``.
    """
    renamed: str | None = None
    namespace: str | None = None
    for rule in remaps:
        key, sep, value = rule.partition(":=")
        prefix, colon, what = key.rpartition(":")
        if not sep or (colon and prefix != name):
            continue
        if what in ("__node", "__name") and renamed is None:
            renamed = value
        elif what == "__ns" and namespace is None:
            namespace = value
    return f"{(namespace or '/').rstrip('/')}/{renamed or name}"


def rcl_values(sections: Mapping[str, Any], fqn: str) -> dict[str, Any]:
    """The values rcl gives node ``fqn`` from a merged mapping (``merge_sections``).

    Each section that applies, in the mapping's order (rcl's: a section's first
    appearance), the later winning.
    """
    given: dict[str, Any] = {}
    for name, values in _node_sections(sections):
        if rcl_applies(name, fqn):
            given.update(values)
    return given


def _node_sections(sections: Mapping[str, Any], prefix: str = "") -> Iterable[tuple[str, Any]]:
    """``(node name, values)`` of every section, a namespace's as rcl names it (``ns/node``)."""
    for key, section in sections.items():
        if isinstance(section, Mapping) and ROS_PARAMETERS not in section:
            yield from _node_sections(section, f"{prefix}{key}/")
        else:
            yield f"{prefix}{key}", section_values(sections, str(key))


def typo_warnings(sections: Mapping[str, Any]) -> list[str]:
    """A warning for each section whose last name is close to, but not, a node of this package.

    A section for another package's node is normal in a shared file and is applied to none
    of ours, silently; ``controler:`` is most likely a typo that runs a node on its defaults.
    """
    found = []
    for key, _ in _node_sections(sections):
        last = key.rpartition("/")[2]
        if "*" in last or last in PACKAGE_NODES:
            continue
        close = difflib.get_close_matches(last, PACKAGE_NODES, n=1, cutoff=TYPO_RATIO)
        if close:
            found.append(
                f"params section {clip(key)!r} applies to no node of shaped_control; "
                f"did you mean {close[0]}?"
            )
    return found


# -- scenario files -----------------------------------------------------------------------


def config_dir() -> Path:
    """The scenario files: the repository's config/ or the installed share/ copy."""
    here = Path(__file__).resolve().parent.parent / "config"
    if here.is_dir():
        return here
    from ament_index_python.packages import (  # noqa: PLC0415 (installed layout only)
        get_package_share_directory,
    )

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
            f"-p {shown(text)} is not of the form node.name=value (e.g. controller.kp=200, "
            "or mode=realtime for a parameter every node shares)"
        )
    return _override(text, node, name, raw)


def ros_override(text: str) -> Override:
    """``[node:]name:=value`` (rcl's ``-p``); without a node it applies to every node."""
    key, sep, raw = text.partition(":=")
    if not sep or not key.rpartition(":")[2]:
        raise ConfigError(f"-p {shown(text)} is not of the form name:=value (e.g. -p kp:=200)")
    node, colon, name = key.rpartition(":")
    owner, dot, own_name = name.partition(".")
    if not colon and dot and owner in PACKAGE_NODES and own_name in _NAMES:
        raise ConfigError(
            f"-p {shown(text)} sets a parameter named {clip(name)!r} on every node: a "
            f"parameter of one node is node:name:=value; did you mean -p {owner}:{own_name}:={raw}?"
        )
    return _override(text, node if colon else WILDCARD, name, raw)


def _override(text: str, section: str, name: str, raw: str) -> Override:
    """The override ``text`` sets: its value read as rcl reads it, ROS's own types checked."""
    try:
        value = parse_value(raw)
    except ConfigError as error:
        raise ConfigError(f"-p {shown(text)}: {error}") from None
    check_ros_native(f"-p {clip(section)}: ", name, value)
    return Override(section_name(section), name, value)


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


def ros_arguments_outside(own: Sequence[str]) -> str:
    """Why ``own`` (a program's arguments before ``--ros-args``) holds a ROS argument; '' if not.

    rcl reads ``--params-file``, ``-p name:=value`` and ``-r from:=to`` only after
    ``--ros-args``; before it they are the program's, and would be refused as unknown.
    """
    for i, token in enumerate(own):
        following = own[i + 1] if i + 1 < len(own) else ""
        ros_form = token in PARAMS_FILE_FLAGS or (
            token in (*PARAM_FLAGS, *REMAP_FLAGS) and ":=" in following
        )
        if ros_form:
            shown_args = clip(f"{token} {following}".strip())
            return (
                f"{shown_args} is a ROS argument: put it after --ros-args (--ros-args {shown_args})"
            )
    return ""


def _values_after(ros: Sequence[str], flags: Sequence[str]) -> list[str]:
    return [ros[i + 1] for i, token in enumerate(ros[:-1]) if token in flags]


@dataclass(frozen=True)
class RosArguments:
    """The params files (read and checked) and ``-p`` overrides among a program's ROS arguments."""

    files: tuple[tuple[str, dict[str, Any]], ...]  # (path, sections), in order
    overrides: tuple[Override, ...]
    remaps: tuple[str, ...] = ()  # the -r rules, for the node's real name
    layers: tuple[dict[str, Any], ...] = ()  # files and -p as sections, in argument order

    @classmethod
    def parse(cls, ros: Sequence[str]) -> RosArguments:
        """Read ``--params-file``, ``-p`` and ``-r`` of ``ros``; raise ConfigError for a bad one."""
        files: list[tuple[str, dict[str, Any]]] = []
        overrides: list[Override] = []
        layers: list[dict[str, Any]] = []
        for i, token in enumerate(ros[:-1]):
            if token in PARAMS_FILE_FLAGS:
                files.append((ros[i + 1], check_params_file(ros[i + 1])))
                layers.append(files[-1][1])
            elif token in PARAM_FLAGS:
                overrides.append(override := ros_override(ros[i + 1]))
                layers.append({override.section: {ROS_PARAMETERS: {override.name: override.value}}})
        remaps = tuple(_values_after(ros, REMAP_FLAGS))
        return cls(tuple(files), tuple(overrides), remaps, tuple(layers))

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
        """The values rcl gives node ``node`` under its real name (``-r __node:=``, ``__ns``).

        Exactly the sections rcl applies to that name, files and ``-p`` merged in argument
        order as rcl merges them; a section that looks like a typo of one of this package's
        nodes is warned about (see ``typo_warnings``).
        """
        merged = merge_sections(self.layers)
        _warn(typo_warnings(merged))
        return rcl_values(merged, node_fqn(node, self.remaps))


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

    @property
    def warnings(self) -> list[str]:
        """What runs but is likely not what was meant (see ``Scenario.warnings``)."""
        return self.scenario.warnings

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


def command_run(params_file: str | None, overrides: Sequence[str]) -> RunConfig:
    """The run of a command's ``--params-file`` (scenario name or file) and its ``-p``."""
    files = [scenario_path(params_file)] if params_file else []
    return resolve_run(files, [cli_override(text) for text in overrides])


def resolve_ros_arguments(
    arguments: RosArguments, values: Mapping[str, Mapping[str, Any]] | None = None
) -> RunConfig:
    """The run that a program's ROS arguments (files, then ``-p``) and ``values`` describe.

    Under ``-r __ns:=/NS`` the nodes are ``/NS/<node>``, and the sections are those rcl
    applies to those names (``in_namespace``).
    """
    namespace = node_fqn("", [rule for rule in arguments.remaps if "__ns:=" in rule])[:-1]
    if not namespace:
        return _resolve(arguments.files, arguments.overrides, values)
    files = [(path, in_namespace(sections, namespace)) for path, sections in arguments.files]
    overrides = [
        Override(section, o.name, o.value)
        for o in arguments.overrides
        for section in in_namespace({o.section: None}, namespace)
    ]
    return _resolve(files, overrides, values)


def in_namespace(sections: Mapping[str, Any], namespace: str) -> dict[str, Any]:
    """The sections of a graph whose nodes are ``NAMESPACE/<node>``, by their bare names.

    A section that rcl applies to every node's name (``/**``, ``NAMESPACE/*``) is the
    graph's ``/**``; one that it applies to one node is that node's. A section named for
    a node of this package that rcl applies to none (``controller`` or ``/controller``
    when the node is ``/ns/controller``) raises ConfigError, as a typo does; others stay
    for ``parameters.resolve`` to judge.
    """
    placed: dict[str, Any] = {}
    for key, section in sections.items():
        found = [name for name in PACKAGE_NODES if rcl_applies(key, f"{namespace}/{name}")]
        if key == WILDCARD or set(NODES) <= set(found):
            _place(placed, WILDCARD, section)
        elif len(found) == 1:
            _place(placed, found[0], section)
        elif key.rpartition("/")[2] in PACKAGE_NODES:
            node = key.rpartition("/")[2]
            raise ConfigError(
                f"section {shown(key)} applies to no node of the graph: under -r "
                f"__ns:={namespace} its nodes are {namespace}/<node>, and rcl applies it to "
                f"/{key.lstrip('/')} only (name it {namespace}/{node}, or /**/{node} for any "
                "namespace)"
            )
        else:
            placed[key] = section
    return placed


def _place(placed: dict[str, Any], target: str, section: Any) -> None:
    """Put ``section`` under ``target``, on top of what is there (a later section wins)."""
    current = placed.get(target)
    if isinstance(current, Mapping) and isinstance(section, Mapping):
        given = {**(current.get(ROS_PARAMETERS) or {}), **(section.get(ROS_PARAMETERS) or {})}
        placed[target] = {ROS_PARAMETERS: given}
    else:
        placed[target] = section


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
    run = RunConfig(merged, resolve(merged))
    run.scenario.check_cost()  # before any node or simulator allocates for it
    _warn(run.warnings)
    return run


#: Warnings printed by this process already: a run resolved twice (``run`` checks every
#: scenario first, then its graph resolves it again) says each thing once.
_WARNED: set[str] = set()


def _warn(warnings: Iterable[str]) -> None:
    """Print each warning once to stderr as ``warning: ...`` (simulate, run, graph come here)."""
    for text in warnings:
        if text not in _WARNED:
            _WARNED.add(text)
            print(f"warning: {text}", file=sys.stderr, flush=True)
