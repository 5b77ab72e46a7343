"""Message definitions and type hashes, read from the installed interface files.

rosbag2 stores, for each topic type, the complete ``ros2msg`` definition: the type's
own ``.msg`` text followed by every type it depends on, each preceded by a line of 80
``=`` and a ``MSG: pkg/msg/Type`` line. Tools that do not know the types (rosbags,
Foxglove, PlotJuggler) decode the bag from that text alone.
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

SEPARATOR = "=" * 80
PRIMITIVES = frozenset(
    {
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
        "int32", "uint32", "int64", "uint64", "string", "wstring",
    }
)  # fmt: skip
STAMP_TYPES = frozenset({"std_msgs/msg/Header", "builtin_interfaces/msg/Time"})
_TYPE_NAME = re.compile(r"^([A-Za-z][\w]*)/(?:msg/)?([A-Za-z]\w*)$")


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


def _dependencies(type_name: str) -> list[str]:
    fields = _fields(_msg_text(type_name), type_name.partition("/")[0])
    return sorted({base for base, _ in fields if base not in PRIMITIVES})


@cache
def _msg_text(type_name: str) -> str:
    return _interface_file(type_name, ".msg").read_text(encoding="utf-8")


@cache
def message_definition(type_name: str) -> str:
    """Return the complete ``ros2msg`` definition of ``type_name`` with all its dependencies.

    Raises
    ------
    BagError
        If the type or one of its dependencies is not installed.

    """
    root = normalize_type(type_name)
    parts = [_msg_text(root).rstrip("\n")]
    seen = {root}

    def append_dependencies(name: str) -> None:
        for dependency in _dependencies(name):
            if dependency not in seen:
                seen.add(dependency)
                parts.append(f"{SEPARATOR}\nMSG: {dependency}\n{_msg_text(dependency).rstrip()}")
                append_dependencies(dependency)

    append_dependencies(root)
    return "\n".join(parts) + "\n"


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
