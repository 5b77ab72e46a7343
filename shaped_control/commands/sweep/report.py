"""The report of `sweep`: rows.json, rows.csv, summary.md and the mismatch study's table."""

from __future__ import annotations

import argparse
import csv
import itertools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shaped_control.commands._shared.tables import markdown_table
from shaped_control.commands.sweep.studies import (
    Arm,
)
from shaped_control.core.formatting import number
from shaped_control.core.sweep import metric_columns, worst_cases

WINDOW_NOTE = (
    "Each row's metrics are those of its own run, in its own residual window (from the end "
    "of its shaper + settle_s to the end of the wait), as `shaped-control simulate` reports "
    "them; its unshaped twin (the same parameters, shaper.type=none) is measured in that "
    "same window, and reduction = 1 - residual_vibration / unshaped_residual_vibration. "
    "shaper_v is the shaper's theoretical residual vibration (open loop) at the plant's "
    "actual hidden mode (hidden_wn_rad_s, hidden_zeta)."
)


def rows_document(
    args: argparse.Namespace, arms: Sequence[Arm], records: Mapping[str, list[dict[str, Any]]]
) -> dict[str, Any]:
    """rows.json: the sweep's definition, its rows, and each arm's worst cases."""
    out: dict[str, Any] = {
        "study": args.study,
        "settle_s": args.settle_s,
        "window": WINDOW_NOTE,
        "units": "SI: m, s, N, rad/s; fractions for saturated_fraction, reduction, shaper_v",
        "arms": {},
    }
    for arm in arms:
        rows = records[arm.name]
        columns = metric_columns(rows, arm.keys)
        worst = {
            column: {
                "value": value,
                "row": index,
                "parameters": {k: rows[index][k] for k in arm.keys},
            }
            for column, (value, index) in worst_cases(rows, columns).items()
        }
        out["arms"][arm.name] = {
            "base_files": list(arm.base_files),
            "axes": arm.keys,
            "random": args.random,
            "seed": (args.seed or 0) if args.random is not None else None,
            "worst": worst,
            "rows": rows,
        }
    return out


def write_rows_csv(
    path: Path, arms: Sequence[Arm], records: Mapping[str, list[dict[str, Any]]]
) -> None:
    """Every arm's rows in one table, ``arm`` and ``row`` first (lists as ``[a; b]``)."""
    columns: list[str] = ["arm", "row"]
    for arm in arms:
        for record in records[arm.name][:1]:
            columns += [c for c in record if c not in columns]
    with path.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, columns, restval="")
        writer.writeheader()
        for arm in arms:
            for index, record in enumerate(records[arm.name]):
                cells = {k: _cell(v) for k, v in record.items()}
                writer.writerow({"arm": arm.name, "row": index, **cells})


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, list):
        return "[" + "; ".join(map(str, value)) + "]"
    return repr(value) if isinstance(value, float) else value


def worst_table(worst: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """A Markdown table: each metric's worst value and the parameters where it occurs.

    Lengths in mm, as every other report shows them (rows.json and rows.csv stay SI).
    """
    rows = []
    for column, found in worst.items():
        shown, shown_unit = found["value"], unit(column)
        if shown_unit == "m" and isinstance(shown, float):
            shown, shown_unit = 1e3 * shown, "mm"
        where = ", ".join(f"{k}={_short(v)}" for k, v in found["parameters"].items())
        value = number(shown) if isinstance(shown, float) else str(shown)
        rows.append((column, value, shown_unit, found["row"], where))
    return markdown_table(("metric", "worst", "unit", "row", "where"), rows)


def unit(column: str) -> str:
    """The SI unit of a metric column, from its name ('' for a fraction)."""
    name = column.rpartition(".")[2]
    if name.endswith("_ms"):
        return "ms"
    if name.endswith("_s") or "delay" in name:
        return "s"
    if "error" in name or "vibration" in name or "deviation" in name:
        return "m"
    if "peak" in name or name.endswith("_n"):
        return "N"
    return ""


def _short(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def report_markdown(
    args: argparse.Namespace, document: Mapping[str, Any], wall_s: float, figures: Sequence[Path]
) -> str:
    """summary.md: what ran, each arm's worst cases, the figures."""
    title = f"study {args.study}" if args.study else "sweep"
    lines = [f"# shaped-control sweep: {title}", ""]
    total = sum(len(a["rows"]) for a in document["arms"].values())
    lines.append(f"{total} rows (each with its unshaped twin) in {wall_s:.1f} s; settle_s = "
                 f"{args.settle_s:g} s.")  # fmt: skip
    lines += ["", document["window"], ""]
    for name, arm in document["arms"].items():
        base = ", ".join(arm["base_files"]) or "the table's defaults"
        lines += [f"## {name}", "", f"Base: {base}; axes: {', '.join(arm['axes'])}; "
                  f"{len(arm['rows'])} rows. Worst case of every metric (largest; smallest for "
                  "reduction):", ""]  # fmt: skip
        lines += [*worst_table(arm["worst"]), ""]
    if figures:
        lines += ["## Figures", ""] + [f"- `{p.name}`" for p in figures]
    return "\n".join(lines).rstrip() + "\n"


def mismatch_summary(records: Mapping[str, list[dict[str, Any]]]) -> str:
    """Markdown: per shaper, the closed-loop reduction beside the open-loop 1 - V."""
    header = ("shaper", "rows", "reduction: worst", "median", "1 - V: worst", "median",
              "rows where the closed loop keeps less than V")  # fmt: skip
    table = []
    for rows in records.values():
        for kind, group in itertools.groupby(
            sorted(rows, key=lambda r: str(r["shaper.type"])), key=lambda r: r["shaper.type"]
        ):
            mine = [r for r in group if r["reduction"] is not None]
            reduction = np.array([r["reduction"] for r in mine])
            theory = 1.0 - np.array([r["shaper_v"] for r in mine])
            better = int(np.sum(reduction > theory))
            table.append((
                kind, len(mine), f"{100 * reduction.min():.1f} %",
                f"{100 * np.median(reduction):.1f} %", f"{100 * theory.min():.1f} %",
                f"{100 * np.median(theory):.1f} %", f"{better} of {len(mine)}",
            ))  # fmt: skip
    lines = ["## Closed loop against the sensitivity curve", "", *markdown_table(header, table)]
    return "\n".join(lines) + "\n"
