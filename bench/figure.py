"""The bench's figure, ``ratios.png``: each comparison's ratio, coloured by its target.

Drawn from the comparisons as ``bench.json`` holds them, so a stored result can be
redrawn without measuring again: ``python -m bench.figure bench/results/realtime.json``
writes ``bench/results/realtime.png``.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

#: Bar colours: the first reference's bar says whether the target is met.
MET, NOT_MET, NO_TARGET = "tab:green", "tab:red", "0.7"


def _rows(comparisons: Sequence[Mapping[str, Any]]) -> list[tuple[str, float, str, str]]:
    """(label, ratio, colour, note) per comparison and reference, in the table's order."""
    rows = []
    for c in comparisons:
        for i, (ref, ratio) in enumerate(c["ratio"].items()):
            targeted = i == 0 and c.get("target") is not None and c.get("met") is not None
            colour = (MET if c["met"] else NOT_MET) if targeted else NO_TARGET
            note = f"target {c['target']}: {'met' if c['met'] else 'NOT met'}" if targeted else ""
            failed = [f"{k} {x['got']:.4g}" for k, x in c.get("checks", {}).items() if not x["met"]]
            if targeted and failed:
                note += f" ({', '.join(failed)})"
            elif targeted and c.get("target_value") is not None and "median" in c:
                note += f" (ours {c['median']['ours']:.4g} {c.get('unit', '')})"
            rows.append((f"{c['name']}\nvs {ref}", float(ratio), colour, note))
    return rows


def ratio_figure(comparisons: Sequence[Mapping[str, Any]], path: Path, title: str) -> Path:
    """A bar per comparison and reference: the ratio (log), green met, red not, grey no target."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.ticker import FuncFormatter

    rows = _rows(comparisons)
    figure = Figure(figsize=(13, 0.55 * len(rows) + 2.2), layout="constrained")
    axes = figure.subplots()
    axes.barh(range(len(rows)), [r[1] for r in rows], color=[r[2] for r in rows])
    for row, c in enumerate(_first_rows(comparisons)):
        if c is not None and c.get("target_ratio"):
            axes.plot([c["target_ratio"]] * 2, [row - 0.4, row + 0.4], color="k", linewidth=2)
    for row, (_, ratio, _, note) in enumerate(rows):
        if note:
            axes.annotate(note, (ratio, row), xytext=(4, 0), textcoords="offset points",
                          va="center", fontsize=7).set_in_layout(False)  # fmt: skip
    axes.set_yticks(range(len(rows)), [r[0] for r in rows], fontsize=7)
    axes.invert_yaxis()
    axes.set_xscale("log")
    ratios = [r[1] for r in rows]
    axes.set_xlim(min(0.5, min(ratios) / 2.0), max(4.0, 6.0 * max(ratios)))  # room for notes
    axes.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axes.xaxis.set_minor_formatter(FuncFormatter(_minor_label))
    axes.axvline(1.0, color="grey", linewidth=0.8)
    axes.set_xlabel("ratio, ours against the reference (medians; > 1: ours is better)")
    axes.set_title(title)
    figure.legend(  # below the axes: inside, it hid the last bars' notes
        handles=[
            Patch(color=MET, label="target met"),
            Patch(color=NOT_MET, label="target not met"),
            Patch(color=NO_TARGET, label="no target (a further reference)"),
            Line2D([], [], color="k", linewidth=2, label="target ratio"),
            Line2D([], [], color="grey", linewidth=0.8, label="ratio 1: as good as the reference"),
        ],
        loc="outside lower center", ncols=3, fontsize="small",
    )  # fmt: skip
    figure.savefig(path, dpi=120)
    return path


def _minor_label(value: float, _: int) -> str:
    """2 and 5 of each decade labelled, the other minor ticks not: a readable log axis."""
    leading = round(value / 10 ** math.floor(math.log10(value))) if value > 0 else 0
    return f"{value:g}" if leading in {2, 5} else ""


def _first_rows(comparisons: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any] | None]:
    """Per row: its comparison where the row is the first reference's, else None."""
    return [c if i == 0 else None for c in comparisons for i in range(len(c["ratio"]))]


def main(argv: Sequence[str]) -> int:
    """Redraw the figure of a stored ``bench.json``: beside it, as ``<name>.png``."""
    if len(argv) != 1 or not Path(argv[0]).is_file():
        print("usage: python -m bench.figure BENCH_JSON (an existing file)", file=sys.stderr)
        return 2
    source = Path(argv[0])
    result = json.loads(source.read_text(encoding="utf-8"))
    ratio_figure(result["comparisons"], source.with_suffix(".png"), figure_title(result))
    return 0


def figure_title(result: Mapping[str, Any]) -> str:
    """What the figure shows: the bench, its size and rounds, when and on how many CPUs."""
    machine = result.get("machine", {})
    return (
        f"bench ({result.get('size')} size, median of {result.get('rounds')} rounds, "
        f"{machine.get('cpus')} CPUs, {result.get('started_utc')}): ours against references"
    )


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
