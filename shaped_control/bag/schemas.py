"""Message definitions and type hashes, read from the installed interface files.

rosbag2 stores, for each topic type, the complete ``ros2msg`` definition, laid out as
rosbag2_cpp's ``LocalMessageDefinitionSource::get_full_text`` does: the type's own
``.msg`` file verbatim, then for every type it depends on (depth first, each level's
dependencies in sorted order, each type once) a newline, a line of 80 ``=``, a
``MSG: pkg/Type`` line that names the type as the referring file spells it, and that
type's file verbatim. Tools that do not know the types (rosbags, Foxglove, PlotJuggler)
decode the bag from that text alone.
"""

from __future__ import annotations

import importlib
import json
import re
from functools import cache
from pathlib import Path
from typing import Any

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

from shaped_control.core.errors import BagError

__all__ = [
    "has_leading_stamp",
    "message_class",
    "message_definition",
    "normalize_type",
    "type_hash",
]

#: What to do when the ROS 2 environment is missing (said by every such error).
ENVIRONMENT_HINT = (
    "start it through ./run.sh, source scripts/env.sh, or source a ROS 2 Jazzy setup.bash "
    "(colcon: install/setup.bash)"
)
SEPARATOR = "=" * 80
PRIMITIVES = frozenset(
    {
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
        "int32", "uint32", "int64", "uint64", "string", "wstring",
    }
)  # fmt: skip
STAMP_TYPES = frozenset({"std_msgs/msg/Header", "builtin_interfaces/msg/Time"})
_TYPE_NAME = re.compile(r"^([A-Za-z][\w]*)/(?:msg/)?([A-Za-z]\w*)$")
# rosbag2's MSG_FIELD_TYPE_REGEX: the first word of each line (a field or constant type).
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+", re.ASCII)


def normalize_type(type_name: str, package: str = "") -> str:
    """Return ``pkg/msg/Type`` for ``pkg/msg/Type``, ``pkg/Type`` or ``Type`` in ``package``."""
    if "/" not in type_name and package:
        type_name = f"{package}/{type_name}"
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise BagError(f"type {type_name!r} is not a message type name: expected pkg/msg/Type")
    return f"{match[1]}/msg/{match[2]}"


def _interface_file(type_name: str, suffix: str) -> Path:
    package, _, name = type_name.split("/")
    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise BagError(
            f"message package {package!r} of {type_name} is not installed: "
            "expected it under AMENT_PREFIX_PATH"
        ) from None
    except OSError:  # ament_index: AMENT_PREFIX_PATH is not set
        raise BagError(
            f"AMENT_PREFIX_PATH is not set, so the definition of {type_name} cannot be found: "
            f"{ENVIRONMENT_HINT}"
        ) from None
    path = share / "msg" / f"{name}{suffix}"
    if not path.is_file():
        raise BagError(f"type {type_name} has no definition file: {path} does not exist")
    return path


def _fields(text: str, package: str) -> list[tuple[str, bool]]:
    """Return (type, is_array) of each field of a ``.msg`` text, constants skipped."""
    fields: list[tuple[str, bool]] = []
    for line in text.splitlines():
        words = line.split("#", 1)[0].split()
        if len(words) < 2 or "=" in words[1] or words[2:3] == ["="]:
            continue
        base = words[0].split("[", 1)[0].split("<=", 1)[0]
        if base not in PRIMITIVES:
            base = "std_msgs/msg/Header" if base == "Header" else normalize_type(base, package)
        fields.append((base, "[" in words[0]))
    return fields


def _dependencies(text: str, package: str) -> list[str]:
    """Return the types a ``.msg`` text uses, spelled as rosbag2 names them, sorted.

    A name keeps the file's spelling (``std_msgs/Header``); a bare ``Type`` becomes
    ``package/Type``. rosbag2 also takes ``wstring`` for a type; here it is a primitive.
    """
    found = {match[1] for match in _FIELD_TYPE.finditer(text)} - PRIMITIVES
    return sorted({name if "/" in name else f"{package}/{name}" for name in found})


@cache
def _msg_text(type_name: str) -> str:
    """Return the type's ``.msg`` file, byte for byte (no newline translation)."""
    return _interface_file(type_name, ".msg").read_bytes().decode("utf-8")


@cache
def message_definition(type_name: str) -> str:
    """Return the complete ``ros2msg`` definition of ``type_name``, as rosbag2 writes it.

    Raises
    ------
    BagError
        If the type or one of its dependencies is not installed.

    """
    seen: set[str] = set()

    def full_text(name: str) -> str:
        text = _msg_text(name)
        for dependency in _dependencies(text, name.partition("/")[0]):
            if dependency not in seen:
                seen.add(dependency)
                nested = full_text(normalize_type(dependency))
                text += f"\n{SEPARATOR}\nMSG: {dependency}\n{nested}"
        return text

    return full_text(normalize_type(type_name))


@cache
def type_hash(type_name: str) -> str:
    """Return the type's ``RIHS01_...`` hash from its installed type description."""
    root = normalize_type(type_name)
    description = json.loads(_interface_file(root, ".json").read_text(encoding="utf-8"))
    for entry in description.get("type_hashes", []):
        if entry.get("type_name") == root:
            return str(entry["hash_string"])
    raise BagError(f"type {root} has no RIHS01 hash in its type description")


@cache
def has_leading_stamp(type_name: str) -> bool:
    """Return True if the type's CDR starts with a time: a Header or a Time first field."""
    root = normalize_type(type_name)
    fields = _fields(_msg_text(root), root.partition("/")[0])
    return bool(fields) and fields[0][0] in STAMP_TYPES and not fields[0][1]


def message_class(type_name: str) -> Any:
    """Return the generated Python message class of ``type_name`` (``pkg/msg/Type``)."""
    package, _, name = normalize_type(type_name).split("/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise BagError(
            f"type {type_name} has no Python message class: install its package, or decode "
            "it from the bag's own definition (TopicInfo.definition)"
        ) from None
