"""The report of `paper`: the claims with their numbers and verdicts, as Markdown and text."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path

from shaped_control import __version__
from shaped_control.commands._shared.metrics_report import summary_table
from shaped_control.commands._shared.tables import markdown_table
from shaped_control.commands.paper.claims import Finding
from shaped_control.commands.paper.compute import (
    GROUP_TITLES,
    PaperRun,
    WindowFlip,
    verdict_counts,
)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _number(value: float) -> str:
    return f"{value:.4g}" if abs(value) < 1e4 else f"{value:,.0f}"


def verdict_detail(finding: Finding, flip: WindowFlip | None = None) -> str:
    """What a verdict rests on: its margin, and how far the window moves before it flips.

    Where the two references disagree, each one's margin and whether the claim holds there.
    """
    reading, margins = finding.reading, finding.reading.margins
    parts = []
    if margins and reading.raw != reading.shaped:
        sides = [
            f"{'holds' if ok else 'fails'} against the {name} reference ({margins[ref].text()})"
            for ok, name, ref in (
                (reading.raw, "unshaped", "raw"),
                (reading.shaped, "shaped", "shaped"),
            )
        ]
        parts.append(", ".join(sides))
    elif margins:
        parts.append(f"margin: {margins['raw'].text()}")
    if flip is not None and flip.text():
        parts.append(flip.text())
    return "; ".join(parts)


def claims_markdown(
    findings: Sequence[Finding], flips: Mapping[str, WindowFlip] | None = None
) -> str:
    """The claims table of report.md: words, place, reading, numbers, verdict."""
    rows = []
    for i, finding in enumerate(findings, start=1):
        claim = finding.claim
        numbers = "<br>".join(
            f"{_cell(label)} = {_number(value)}" for label, value in finding.reading.numbers.items()
        )
        detail = verdict_detail(finding, (flips or {}).get(claim.key))
        verdict = f"**{finding.verdict.value}**" + (f"<br>{_cell(detail)}" if detail else "")
        rows.append((i, claim.source, f"“{_cell(claim.quote)}”", _cell(claim.criterion), numbers,
                     verdict))  # fmt: skip
    header = ("#", "where", "the paper says", "read as", "numbers", "verdict")
    lines = markdown_table(header, rows)
    return "\n".join(lines)


def claims_table(findings: Sequence[Finding], flips: Mapping[str, WindowFlip] | None = None) -> str:
    """The plain-text summary printed at the end: one line per claim, then its detail."""
    rows = [(str(i), f.claim.key, f.claim.source, f.verdict.value)
            for i, f in enumerate(findings, start=1)]  # fmt: skip
    head = ("#", "claim", "where", "verdict")
    widths = [max(len(r[c]) for r in [head, *rows]) for c in range(4)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines.append("-" * len(lines[0]))
    for row, finding in zip(rows, findings, strict=True):
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())
        if detail := verdict_detail(finding, (flips or {}).get(finding.claim.key)):
            lines.append(f"    {detail}")
    return "\n".join([*lines, "", f"{tally(findings)}"])


def tally(findings: Sequence[Finding]) -> str:
    """``15 claims: 7 holds, ...``."""
    counts = ", ".join(f"{n} {v}" for v, n in verdict_counts(findings).items())
    return f"{len(findings)} claim{'' if len(findings) == 1 else 's'}: {counts}"


#: What each shaper.placement does, as the report says it.
_PLACEMENT = {
    "modal": "each impulse between two samples split between them so that its vibration at "
    "the design mode is kept (V = 0 on the grid)",
    "linear": "each impulse between two samples split linearly between them, keeping its sum "
    "and its time (the first moment)",
}


def placement_line(result: PaperRun) -> str:
    """How the runs' shaper impulses were put on the control grid (shaper.placement)."""
    used = sorted({str(run.config.values["shaper"]["placement"]) for run in result.runs})
    said = "; ".join(f"{name} ({_PLACEMENT[name]})" for name in used)
    return f"Shaper impulse placement (`shaper.placement`): {said}."


def report_markdown(result: PaperRun, figures: Sequence[tuple[str, Path]]) -> str:
    """report.md: the claims with their numbers and verdicts, then the figures."""
    lines = [
        "# The paper, claim by claim",
        "",
        f"shaped_control {__version__}, {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC. "
        f"Engine: {result.engine}. {len(result.runs)} runs; each group of runs is compared "
        f"in one shared window (the residual window opens {result.settle_s:g} s after the "
        "longest shaper of the group has finished).",
    ]
    lines.append(placement_line(result))
    if result.overrides:
        lines.append("Set on every run: " + ", ".join(f"`{t}`" for t in result.overrides) + ".")
    if result.graph_vs_offline is not None:
        lines.append(
            "The same matrix through the offline simulator: the largest difference of any "
            f"metric is {result.graph_vs_offline:.1e} (SI units)."
        )
    else:
        lines.append(
            "The graph's lockstep runs give the same numbers to about 1e-13 (without "
            "`--offline` the report measures the difference)."
        )
    lines += [
        "",
        f"**{tally(result.findings)}.** A claim holds if it holds measured "
        "against the unshaped reference (the paper's measure: the deviation from the "
        "desired trajectory of Fig. 5); it holds only against the shaped reference if it "
        "holds once the shaper's delay is taken out of the errors. Every verdict is "
        "computed from the numbers beside it.",
        "",
        "## Claims",
        "",
        claims_markdown(result.findings, result.flips),
    ]
    if result.left_out:
        lines += ["", "Not checked (their runs were not in this matrix): "
                  + ", ".join(result.left_out) + "."]  # fmt: skip
    lines += ["", "## Metrics by group", ""]
    for group, runs in result.metrics.items():
        lines += [f"### {group}: {GROUP_TITLES[group]}", "", "```", summary_table(runs), "```", ""]
    lines += ["## Figures", ""]
    for caption, path in figures:
        lines += [f"### {caption}", "", f"![{caption}]({path.name})", ""]
    rows = []
    for run in result.runs:
        outcome = result.outcomes[run.case.name]
        values = ", ".join(
            f"{section}.{name}={value}" for section, named in run.values.items()
            for name, value in named.items()
        ) or "-"  # fmt: skip
        rows.append((run.case.name, run.path.name, _cell(values), len(outcome.signals.t_s),
                     f"{outcome.wall_s:.1f}"))  # fmt: skip
    header = ("run", "scenario", "values on top", "steps", "wall [s]")
    lines += ["## Runs", "", *markdown_table(header, rows)]
    return "\n".join(lines) + "\n"
