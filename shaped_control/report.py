"""Reports of runs: the side-by-side summary table and the paper-style PNG figures.

Both take named RunSignals/Metrics, whether they come from the simulator, the live graph
or a bag, so every command shows results the same way.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shaped_control.core.errors import ConfigError
from shaped_control.core.metrics import Metrics, RunSignals

#: Rows of the summary table: (label, unit, getter); a getter may give None (not known).
_ROWS: tuple[tuple[str, str, Callable[[Metrics], float | None]], ...] = (
    ("m1 rms error vs raw ref", "mm", lambda m: 1e3 * m.m1.rms_error),
    ("m1 max error vs raw ref", "mm", lambda m: 1e3 * m.m1.max_error),
    ("m1 rms error vs shaped ref", "mm", lambda m: 1e3 * m.m1.rms_error_shaped),
    ("m1 max error vs shaped ref", "mm", lambda m: 1e3 * m.m1.max_error_shaped),
    ("m2 rms error vs raw ref", "mm", lambda m: 1e3 * m.m2.rms_error),
    ("m2 max error vs raw ref", "mm", lambda m: 1e3 * m.m2.max_error),
    ("m2 rms error vs shaped ref", "mm", lambda m: 1e3 * m.m2.rms_error_shaped),
    ("m2 max error vs shaped ref", "mm", lambda m: 1e3 * m.m2.max_error_shaped),
    ("m2 residual deflection |x2-x1|", "mm", lambda m: 1e3 * m.residual.residual_vibration),
    ("m2 residual tool |x2-target|", "mm", lambda m: 1e3 * m.residual.residual_deviation),
    ("peak |u| applied", "N", lambda m: m.effort.peak),
    ("peak |command| before clamp", "N", lambda m: m.effort.peak_command),
    ("saturated", "ms", lambda m: m.effort.saturated_ms),
    ("saturated", "%", lambda m: 100.0 * m.effort.saturated_fraction),
    ("shaper delay (its time cost)", "s", lambda m: m.shaper_delay_s),
)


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
    from matplotlib.figure import Figure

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


def summary_table(results: Mapping[str, Metrics]) -> str:
    """A plain-text table: one column per run, one row per metric."""
    names = list(results)
    label_width = max(len(f"{label} [{unit}]") for label, unit, _ in _ROWS)
    widths = [max(10, len(name)) for name in names]
    header = (
        " " * label_width + "  " + "  ".join(n.rjust(w) for n, w in zip(names, widths, strict=True))
    )
    lines = [header, "-" * len(header)]
    for label, unit, get in _ROWS:
        values = [get(results[n]) for n in names]
        cells = [
            ("-" if value is None else f"{value:.3f}").rjust(w)
            for value, w in zip(values, widths, strict=True)
        ]
        lines.append(f"{label} [{unit}]".ljust(label_width) + "  " + "  ".join(cells))
    lines.append(window_line(results))
    return "\n".join(lines)


def window_line(results: Mapping[str, Metrics]) -> str:
    """Where the table's figures were measured: one line (the windows, if they differ)."""
    windows = {m.residual.window_s for m in results.values()}
    durations = {m.duration_s for m in results.values()}
    residual = "; ".join(f"{a:.3f} to {b:.3f} s" for a, b in sorted(windows))
    duration = "; ".join(f"{a:.3f} to {b:.3f} s" for a, b in sorted(durations))
    shared = "shared " if len(results) > 1 and len(windows) == 1 else ""
    return f"{shared}residual window {residual}; errors, effort and saturation over {duration}"


def shaping_effect(results: Mapping[str, Metrics]) -> list[str]:
    """One sentence per shaped run that has its unshaped twin (``X_unshaped`` and ``X_...``).

    Each says what the shaper buys (the residual deflection it removes) and what it costs
    (its delay).
    """
    lines = []
    for name, base in results.items():
        if not name.endswith("_unshaped"):
            continue
        stem = name.removesuffix("_unshaped")
        before = base.residual.residual_vibration
        for other, shaped in results.items():
            if other == name or not other.startswith(stem + "_") or before <= 0.0:
                continue
            after = shaped.residual.residual_vibration
            lines.append(
                f"{other}: residual vibration of m2 {1e3 * after:.1f} mm against "
                f"{1e3 * before:.1f} mm in {name}, {100 * (1 - after / before):.0f} % less, "
                f"for {shaped.shaper_delay_s:.3f} s of shaper delay"
            )
    return lines


def plot_run(signals: RunSignals, title: str, path: Path) -> Path:
    """Figure like the paper's Figs. 6-9: tracking error of m1 and m2, and the effort.

    A middle panel adds m1 against the shaped reference: the feedback's own tracking,
    apart from the delay that the shaper adds to the move.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_err, ax_fb, ax_u) = plt.subplots(
        3, 1, figsize=(8, 7.5), sharex=True, constrained_layout=True,
        gridspec_kw={"height_ratios": [2, 1, 1.5]},
    )  # fmt: skip
    t = np.asarray(signals.t_s)
    ax_err.plot(t, 1e3 * (signals.x1 - signals.raw_pos), label="m1: x1 - xd")
    ax_err.plot(t, 1e3 * (signals.x2 - signals.raw_pos), label="m2: x2 - xd")
    ax_err.set_ylabel("error vs unshaped\nreference [mm]")
    ax_err.set_title(title)
    ax_err.legend(loc="upper right")
    feedback_error = 1e3 * (signals.x1 - signals.shaped_pos)
    ax_fb.plot(t, feedback_error, color="tab:green", label="x1 - shaped xd")
    ax_fb.set_ylabel("m1 vs shaped\nreference [mm]")
    ax_fb.legend(loc="upper right")
    ax_u.plot(t, signals.effort_n, color="tab:red", linewidth=0.8)
    ax_u.axhline(signals.umax_n, color="k", linestyle="--", linewidth=0.8)
    ax_u.axhline(-signals.umax_n, color="k", linestyle="--", linewidth=0.8)
    ax_u.set_ylabel("actuator effort [N]")
    ax_u.set_xlabel("time [s]")
    for ax in (ax_err, ax_fb, ax_u):
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_comparison(runs: Mapping[str, RunSignals], path: Path) -> Path:
    """All runs' error of m2 (the hidden mode) and effort on shared axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_m1, ax_m2, ax_u) = plt.subplots(
        3, 1, figsize=(9, 8), sharex=True, constrained_layout=True
    )
    for name, s in runs.items():
        ax_m1.plot(s.t_s, 1e3 * (s.x1 - s.raw_pos), label=name, linewidth=0.9)
        ax_m2.plot(s.t_s, 1e3 * (s.x2 - s.raw_pos), label=name, linewidth=0.9)
        ax_u.plot(s.t_s, s.effort_n, label=name, linewidth=0.7)
    ax_m1.set_ylabel("m1 error [mm]")
    ax_m2.set_ylabel("m2 error [mm]")
    ax_u.set_ylabel("effort [N]")
    ax_u.set_xlabel("time [s]")
    for ax in (ax_m1, ax_m2, ax_u):
        ax.grid(True, alpha=0.3)
    ax_m1.legend(loc="upper right", fontsize="small")
    ax_m1.set_title("Tracking error against the unshaped reference, and actuator effort")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
