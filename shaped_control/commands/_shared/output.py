"""The files a command writes: JSON text, the path of a figure, the folder of figures.

And the lines that explain a report's columns (``legend``); how a number is shown is
``core.formatting``'s.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from shaped_control.core.errors import ConfigError
from shaped_control.core.formatting import number


def parameters_text(values: Mapping[str, Any]) -> str:
    """Parameters as a person reads them: ``type zvd, wn_rad_s 12.57, zeta 0.3507``.

    Floats with four significant digits (``number``), lists as ``[6.62, 31.0]``; the
    params file written beside keeps every digit.
    """

    def shown(value: Any) -> str:
        if isinstance(value, float):
            return number(value)
        if isinstance(value, list | tuple):
            return "[" + ", ".join(shown(item) for item in value) + "]"
        return str(value)

    return ", ".join(f"{name} {shown(value)}" for name, value in values.items())


def legend(entries: Mapping[str, str]) -> str:
    """The lines under a table that say what its columns mean: ``name: meaning``."""
    return "\n".join(f"  {name}: {meaning}" for name, meaning in entries.items())


def _finite_or_none(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {key: _finite_or_none(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_finite_or_none(item) for item in value]
    return value


def json_text(data: Any, indent: int | None = 2) -> str:
    """``data`` as JSON, a NaN or an infinity as null: JSON has no such numbers."""
    return json.dumps(_finite_or_none(data), indent=indent, allow_nan=False)


def figure_formats() -> list[str]:
    """The file extensions matplotlib can write a figure as."""
    from matplotlib.figure import Figure  # noqa: PLC0415 (matplotlib is slow: on use only)

    return sorted(Figure().canvas.get_supported_filetypes())


def figure_path(option: str, path: Path, name: str) -> Path:
    """The exact file a figure asked for with ``option`` goes to; its folder made.

    A folder (or a path ending in ``/``) gets ``<name>.png`` inside; a name without an
    extension gets ``.png``. An extension matplotlib cannot write is refused, naming those
    it can.
    """
    if path.is_dir() or str(path).endswith(os.sep):
        path = path / f"{name}.png"
    elif not path.suffix:
        path = path.with_suffix(".png")
    formats = figure_formats()
    if path.suffix[1:].lower() not in formats:
        raise ConfigError(
            f"{option} {str(path)!r}: {path.suffix!r} is not a figure format: expected one of "
            + ", ".join(f".{f}" for f in formats)
        )
    blocked = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
    if blocked is not None:
        raise ConfigError(f"{option} {str(path)!r}: {str(blocked)!r} is a file, not a folder")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(
            f"{option} {str(path)!r}: its folder cannot be made: {error.strerror}"
        ) from None
    return path


def plot_folder(plots: str | None, bags: Sequence[str]) -> Path:
    """The folder for the figures of a command that reads bags: ``--plots`` or the first's.

    Made if need be; a path that cannot be a folder is refused.
    """
    folder = Path(plots) if plots else Path(bags[0]).resolve().parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(f"--plots {str(folder)!r} cannot be a folder: {error.strerror}") from None
    return folder


def file_name(label: str) -> str:
    """A label as a file name: folders and the repeat mark become underscores."""
    return label.replace("/", "_").replace(" #", "_")


def progress(text: str) -> None:
    """Say how far a long command has come: one line on stderr, at once."""
    print(text, file=sys.stderr, flush=True)
