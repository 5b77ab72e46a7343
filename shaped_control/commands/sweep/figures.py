"""Figures and the mismatch table of `shaped-control sweep`, drawn from its rows alone.

An arm's swept parameters that take more than one value are its axes: numbers are axes
of a plot, anything else (a shaper type, a controller type) separates the panels. Two
or more numeric axes on a grid give heat maps over the first two (each cell the worst
over the others), one numeric axis gives curves, a random sample gives scatter plots,
none gives bars.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shaped_control.commands._shared.plotting import pyplot
from shaped_control.commands.sweep.studies import Arm
from shaped_control.config import cli_override, resolve_run
from shaped_control.core.shapers import sensitivity_curve

#: What the figures show: (column suffix, label, scale), the worst of each is the largest
#: but for the reduction (the smallest).
PLOTTED = (
    ("residual_vibration", "residual vibration |x2-x1| [mm]", 1e3),
    ("reduction", "reduction of the residual [%]", 100.0),
    ("m1.rms_error", "m1 rms error [mm]", 1e3),
    ("effort.peak", "peak |u| [N]", 1.0),
)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def column(records: Sequence[Mapping[str, Any]], suffix: str) -> str | None:
    """The first column named ``suffix`` or ending in ``.suffix`` (not the twin's)."""
    for name in records[0] if records else ():
        if (name == suffix or name.endswith("." + suffix)) and not name.startswith("unshaped"):
            return name
    return None


def _value(record: Mapping[str, Any], name: str, scale: float) -> float:
    value = record.get(name)
    return scale * float(value) if _is_number(value) else math.nan


def _split_axes(arm: Arm, records: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[str]]:
    """(numeric axes, other axes) of ``arm`` that take more than one value."""
    numeric, other = [], []
    for key in arm.keys:
        values = [r[key] for r in records]
        if len({str(v) for v in values}) < 2:
            continue
        (numeric if all(_is_number(v) for v in values) else other).append(key)
    return numeric, other


def _panels(records: Sequence[Mapping[str, Any]], other: Sequence[str]) -> dict[str, list[int]]:
    """Record indices per combination of the non-numeric axes (one panel each)."""
    panels: dict[str, list[int]] = {}
    for i, record in enumerate(records):
        label = ", ".join(f"{key}={record[key]}" for key in other) or "all rows"
        panels.setdefault(label, []).append(i)
    return panels


def _worst(values: Sequence[float], suffix: str) -> float:
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return math.nan
    return min(finite) if suffix == "reduction" else max(finite)


def _grid_figure(arm: Arm, records: Sequence[Mapping[str, Any]], numeric: Sequence[str],
                 other: Sequence[str], folder: Path) -> list[Path]:  # fmt: skip
    """Heat maps over the first two numeric axes, each cell the worst over the other axes.

    One PNG per arm with a panel per metric when no other axis separates panels, else one
    PNG per metric with a panel per combination of the other axes.
    """
    xkey, ykey = numeric[0], numeric[1]
    panels = _panels(records, other)
    shown = [(s, lab, sc, c) for s, lab, sc in PLOTTED if (c := column(records, s)) is not None]
    rest = ", ".join(k.rpartition(".")[2] for k in numeric[2:])
    note = f"; each cell: the worst over {rest}" if rest else ""
    figures: dict[str, tuple[str, list[Any]]] = {}
    if len(panels) == 1:
        members = next(iter(panels.values()))
        figures[f"heatmap_{arm.name}.png"] = (
            f"{arm.name}{note}",
            [(item, item[1], members) for item in shown],
        )
    else:
        for item in shown:
            figures[f"heatmap_{arm.name}_{item[0].replace('.', '_')}.png"] = (
                f"{arm.name}: {item[1]}{note}",
                [(item, title, members) for title, members in panels.items()],
            )
    return [
        _heat_maps(records, xkey, ykey, maps, title=title, path=folder / name)
        for name, (title, maps) in figures.items()
    ]


def _cells(records: Sequence[Mapping[str, Any]], xkey: str, ykey: str, *, name: str,
           suffix: str, scale: float, members: Sequence[int]) -> np.ndarray:  # fmt: skip
    """The (y, x) grid of one panel: each cell the worst of its members' values."""
    xs = sorted({r[xkey] for r in records})
    ys = sorted({r[ykey] for r in records})
    cells = np.full((len(ys), len(xs)), math.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            values = [_value(records[m], name, scale) for m in members
                      if records[m][xkey] == x and records[m][ykey] == y]  # fmt: skip
            cells[i, j] = _worst(values, suffix)
    return cells


def _is_constant(cells: np.ndarray) -> bool:
    """No finite cell, or all the same to 1e-9 of their size: a panel that says nothing."""
    finite = cells[np.isfinite(cells)]
    return finite.size == 0 or np.ptp(finite) <= 1e-9 * max(float(np.max(np.abs(finite))), 1e-300)


def _grid_ticks(ax: Any, xs: Sequence[float], ys: Sequence[float]) -> None:
    """Ticks at the grid's values (every other one, or fewer, on a crowded axis)."""
    for values, set_ticks in ((xs, ax.set_xticks), (ys, ax.set_yticks)):
        every = max(1, math.ceil(len(values) / 10))
        kept = list(values)[::every]
        set_ticks(kept, [f"{v:.3g}" for v in kept], fontsize="x-small")


def _heat_maps(records: Sequence[Mapping[str, Any]], xkey: str, ykey: str,
               panels: Sequence[tuple[tuple[str, str, float, str], str, Sequence[int]]],
               *, title: str, path: Path) -> Path:  # fmt: skip
    """One figure of heat maps: (metric, panel title, record indices) per panel.

    Panels of one metric share one colour scale; panels of different metrics (units
    differ) have one each. A constant panel is left out and named in the title.
    """
    plt = pyplot()
    xs = sorted({r[xkey] for r in records})
    ys = sorted({r[ykey] for r in records})
    drawn, flat = [], []
    for (suffix, label, scale, name), panel_title, members in panels:
        cells = _cells(records, xkey, ykey, name=name, suffix=suffix, scale=scale, members=members)
        (flat if _is_constant(cells) else drawn).append((cells, panel_title, label))
    shared = len({label for _, _, label in drawn}) == 1 and len(drawn) > 1
    finite = [c[np.isfinite(c)] for c, _, _ in drawn if np.isfinite(c).any()]
    scale_range = (min(map(np.min, finite)), max(map(np.max, finite))) if finite else (0, 1)
    cols = min(4, len(drawn)) if len(drawn) != 4 else 2
    rows_n = max(1, math.ceil(len(drawn) / max(cols, 1)))
    fig, axes = plt.subplots(rows_n, max(cols, 1), figsize=(max(4.6 * cols, 7), 3.8 * rows_n + 0.6),
                             squeeze=False, constrained_layout=True)  # fmt: skip
    for ax, (cells, panel_title, label) in zip(axes.flat, drawn, strict=False):
        norm = {"vmin": scale_range[0], "vmax": scale_range[1]} if shared else {}
        image = ax.pcolormesh(_edges(xs), _edges(ys), cells, shading="flat", cmap="viridis",
                              **norm)  # fmt: skip
        if not shared:
            fig.colorbar(image, ax=ax, label=label)
        _annotate_cells(ax, image, cells, xs, ys)
        _grid_ticks(ax, xs, ys)
        ax.set_xlabel(xkey)
        ax.set_ylabel(ykey)
        ax.set_title(panel_title, fontsize="small")
    if shared:
        fig.colorbar(image, ax=list(axes.flat[: len(drawn)]), label=drawn[0][2])
    for ax in list(axes.flat)[len(drawn) :]:
        ax.set_visible(False)
    own = "; a colour scale per panel: their units differ" if len(drawn) > 1 and not shared else ""
    left_out = f"\nleft out, constant: {', '.join(t for _, t, _ in flat)}" if flat else ""
    fig.suptitle(title + own + left_out, fontsize="medium")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _annotate_cells(ax: Any, image: Any, cells: np.ndarray, xs: Sequence[float],
                    ys: Sequence[float]) -> None:  # fmt: skip
    """Each cell's value written on it (a grid of at most 64 cells)."""
    if len(xs) * len(ys) > 64:
        return
    bright = image.norm(cells) > 0.6  # dark text on the bright end of the map
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            ax.text(x, y, f"{cells[i, j]:.3g}", ha="center", va="center",
                    fontsize="x-small", color="k" if bright[i, j] else "w")  # fmt: skip


def _edges(values: Sequence[float]) -> np.ndarray:
    """Cell edges around sorted centres (midpoints; the outer cells as wide as their inner)."""
    centres = np.asarray(values, dtype=float)
    if centres.size == 1:
        return np.array([centres[0] - 0.5, centres[0] + 0.5])
    middles = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate(([2 * centres[0] - middles[0]], middles, [2 * centres[-1] - middles[-1]]))


def _line_figure(arm: Arm, records: Sequence[Mapping[str, Any]], numeric: Sequence[str],
                 other: Sequence[str], folder: Path, *, scatter: bool) -> list[Path]:  # fmt: skip
    """Curves of each plotted metric against the numeric axis (scatter: against each)."""
    plt = pyplot()
    shown = [(s, lab, sc, column(records, s)) for s, lab, sc in PLOTTED]
    shown = [item for item in shown if item[3] is not None]
    keys = list(numeric)
    fig, axes = plt.subplots(len(shown), len(keys), figsize=(5 * len(keys), 2.6 * len(shown)),
                             squeeze=False, constrained_layout=True)  # fmt: skip
    panels = _panels(records, other)
    for (_, label, scale, name), row_axes in zip(shown, axes, strict=True):
        for key, ax in zip(keys, row_axes, strict=True):
            for title, members in panels.items():
                x = [records[m][key] for m in members]
                y = [_value(records[m], name, scale) for m in members]
                if scatter:
                    ax.plot(x, y, ".", label=title, markersize=4)
                else:
                    ax.plot(x, y, "o-", label=title, markersize=3)
            ax.set_xlabel(key)
            ax.set_ylabel(label, fontsize="small")
            ax.grid(True, alpha=0.3)
    if len(panels) > 1:
        axes[0][0].legend(fontsize="x-small")
    fig.suptitle(arm.name)
    path = folder / f"{'scatter' if scatter else 'curves'}_{arm.name}.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return [path]


def _bar_figure(arm: Arm, records: Sequence[Mapping[str, Any]], other: Sequence[str],
                folder: Path) -> list[Path]:  # fmt: skip
    """Bars of each plotted metric, one per row, when no swept parameter is a number."""
    plt = pyplot()
    shown = [(lab, sc, c) for s, lab, sc in PLOTTED if (c := column(records, s)) is not None]
    labels = [", ".join(f"{key}={r[key]}" for key in other) or f"row {i}"
              for i, r in enumerate(records)]  # fmt: skip
    fig, axes = plt.subplots(len(shown), 1, figsize=(max(6, 0.9 * len(labels) + 2),
                             2.4 * len(shown)), squeeze=False, constrained_layout=True)  # fmt: skip
    for (label, scale, name), ax in zip(shown, axes[:, 0], strict=True):
        ax.bar(range(len(records)), [_value(r, name, scale) for r in records])
        ax.set_ylabel(label, fontsize="small")
        ax.set_xticks(range(len(records)), labels, fontsize="x-small", rotation=20)
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(arm.name)
    path = folder / f"bars_{arm.name}.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return [path]


def mismatch_figure(arm: Arm, records: Sequence[Mapping[str, Any]], folder: Path) -> Path:
    """Per shaper: closed-loop vibration left (1 - reduction) and V at the actual mode."""
    plt = pyplot()
    kinds = list(dict.fromkeys(r["shaper.type"] for r in records))
    cols = 4
    fig, axes = plt.subplots(math.ceil(len(kinds) / cols), cols, figsize=(16, 7.5),
                             squeeze=False, sharey=True, constrained_layout=True)  # fmt: skip
    ratios = [r["frequency_ratio"] for r in records]
    grid = np.linspace(0.9 * min(ratios), 1.1 * max(ratios), 300)
    masses = sorted({r["plant.m2_kg"] for r in records})
    colours = plt.cm.plasma(np.linspace(0.0, 0.85, len(masses)))
    for ax, kind in zip(axes.flat, kinds, strict=False):
        # the shaper as the rows ran it (type, order, ...) on the base's own plant
        row = arm.rows[next(i for i, r in enumerate(records) if r["shaper.type"] == kind)]
        design = [cli_override(t) for t in row if not t.startswith("plant.")]
        scenario = resolve_run(arm.base_files, design).scenario
        zeta = scenario.plant.second_mode.zeta
        curve = sensitivity_curve(scenario.shaper, zeta, grid)
        ax.plot(grid, curve, "k-", linewidth=1, label=f"V, open loop (zeta {zeta:.3g})")
        mine = [r for r in records if r["shaper.type"] == kind]
        ax.plot([r["frequency_ratio"] for r in mine], [r["shaper_v"] for r in mine], "o",
                mfc="none", mec="0.4", markersize=6, label="V at the actual mode")  # fmt: skip
        for mass, colour in zip(masses, colours, strict=True):
            points = [r for r in mine if r["plant.m2_kg"] == mass and r["reduction"] is not None]
            left = [1 - r["reduction"] for r in points]
            ax.plot([r["frequency_ratio"] for r in points], left, ".", color=colour,
                    markersize=8, label=f"closed loop, m2={mass:.3g} kg")  # fmt: skip
        ax.set_title(kind)
        ax.set_xlabel("actual hidden wn / design wn")
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(kinds) :]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("vibration left (1 - reduction; V)")
    axes.flat[0].legend(fontsize="x-small")
    fig.suptitle(f"{arm.name}: closed-loop residual against the shaper's sensitivity curve")
    path = folder / f"{arm.name}_sensitivity.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def sweep_figures(
    arms: Sequence[Arm], records: Mapping[str, list[dict[str, Any]]], folder: Path,
    *, random: bool, study: str | None,
) -> list[Path]:  # fmt: skip
    """Every figure of a sweep, written into ``folder``; the paths."""
    written: list[Path] = []
    for arm in arms:
        rows = records[arm.name]
        numeric, other = _split_axes(arm, rows)
        if study == "mismatch":
            written.append(mismatch_figure(arm, rows, folder))
        if len(numeric) >= 2 and not random:
            written += _grid_figure(arm, rows, numeric, other, folder)
        elif not numeric:
            written += _bar_figure(arm, rows, other, folder)
        else:
            written += _line_figure(arm, rows, numeric, other, folder, scatter=random)
    return written
