"""Run folders: where a command writes its results, and the one check of ``--out``."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path

from shaped_control.bag.writer import fresh_directory
from shaped_control.core.errors import ConfigError


def check_out(out: Path) -> None:
    """Refuse a parent folder for run folders that is, or lies under, a file."""
    blocked = next((p for p in (out, *out.parents) if p.exists() and not p.is_dir()), None)
    if blocked is not None:
        raise ConfigError(f"--out {str(out)!r}: {str(blocked)!r} is a file, not a folder")


def new_run_folder(parent: Path, label: str) -> Path:
    """A fresh, clearly named folder for one run (UTC time, never reused: ``-2`` added)."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    return fresh_directory(parent, f"{stamp}-{label}")


def unique_names(paths: Sequence[Path]) -> list[str]:
    """Each scenario's folder name: its file's stem, a repeat numbered (``pid_zv-2``)."""
    names: list[str] = []
    for path in paths:
        name, n = path.stem, 1
        while name in names:
            n += 1
            name = f"{path.stem}-{n}"
        names.append(name)
    return names


def check_graph_files(paths: Sequence[Path]) -> None:
    """Have rcl read every scenario file as the graph will, before any runs."""
    from shaped_control.nodes.spin import (  # noqa: PLC0415 (rclpy: only graph runs load it)
        check_ros_arguments,
        require_ros_environment,
    )

    require_ros_environment()
    for path in paths:
        try:
            check_ros_arguments(["graph", "--ros-args", "--params-file", str(path)])
        except ConfigError as error:
            raise ConfigError(f"scenario {path}: {error}") from None
