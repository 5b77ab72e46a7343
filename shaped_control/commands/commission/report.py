"""The report of `commission`: the verification table and the Markdown of the whole chain."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

from shaped_control.commands._shared.output import parameters_text
from shaped_control.commands._shared.tables import markdown_table
from shaped_control.commands.commission.design import MultiModeDesign
from shaped_control.commands.identify.report import identified_modes_table
from shaped_control.core.identify import Identification


def verification_table(rows: Mapping[str, Mapping[str, Any]]) -> str:
    """The verification, one line per run: each shaper's delay beside what it removes."""
    header = (
        f"{'run':<16} {'type':<6} {'delay [s]':>9} {'|x2-x1| [mm]':>13} {'removed':>8} "
        f"{'|x2-target| [mm]':>17} {'peak |u| [N]':>13}"
    )
    lines = [header, "-" * len(header)]
    for name, row in rows.items():
        removed = row["removed_fraction"]
        share = "-" if removed is None else f"{100 * removed:.1f} %"
        lines.append(
            f"{name:<16} {row['shaper']['type']:<6} {row['shaper_delay_s']:>9.3f} "
            f"{1e3 * row['residual_vibration_m']:>13.3f} {share:>8} "
            f"{1e3 * row['residual_deviation_m']:>17.3f} {row['peak_effort_n']:>13.2f}"
        )
    return "\n".join(lines)


def report_markdown(
    args: argparse.Namespace,
    result: Identification,
    summary: Mapping[str, Any],
    recommended_type: str,
    multimode: MultiModeDesign | None,
) -> str:
    """The Markdown report of the whole chain."""
    mode, band, rows = summary["identified"], summary["band"], summary["verification"]
    recommended = summary["recommended"]
    window = rows["unshaped"]["window_s"]
    lines = [
        "# Commissioning report",
        "",
        f"Excitation: `{args.params_file}` {' '.join(args.param)} ({summary['excitation']}).",
        "",
        "## Identified modes",
        "",
        "```",
        identified_modes_table({"excitation": result}),
        "```",
        "",
        *[f"- {line}" for line in result.statements()],
        "",
        "![identification](identify.png)",
        "",
        "## Recommended shaper",
        "",
        f"For the structural mode {mode['wn_rad_s']:.4f} rad/s, zeta {mode['zeta']:.4f}: band "
        f"{band['wn_rad_s'][0]:.3f} to {band['wn_rad_s'][1]:.3f} rad/s, zeta "
        f"{band['zeta'][0]:.4f} to {band['zeta'][1]:.4f}, tolerance {args.tolerance:g}: "
        f"{parameters_text(recommended['params'])} ({recommended['duration_s']:.3f} s, worst "
        f"vibration in the band {100 * recommended['worst_vibration']:.2f} %).",
        "",
        *_multimode_lines(recommended_type, recommended["duration_s"], multimode),
        f"Written to `commissioned_shaper.yaml`: {parameters_text(summary['commissioned'])}.",
        "",
        "## Verification (the paper's move, same machine)",
        "",
        f"Residual window shared by the {len(rows)} runs: {window[0]:.3f} to {window[1]:.3f} s "
        "(it opens when the longest shaper has finished). "
        f"Nominal: {parameters_text(summary['nominal'])}.",
        "",
        "```",
        verification_table(rows),
        "```",
        "",
        *_without_multimode_lines(rows, summary["without_multimode"]),
        "![comparison](comparison.png)",
        "",
    ]
    return "\n".join(lines)


def _multimode_lines(
    recommended_type: str, structural_s: float, multimode: MultiModeDesign | None
) -> list[str]:
    """The report's paragraph on the loop modes: shaped how, what it leaves, what it costs."""
    if multimode is None:
        return ["No loop mode identified: the commissioned shaper is the structural one.", ""]
    chosen = multimode.params["type"]
    why = (
        "the recommended type"
        if chosen == recommended_type
        else f"not the recommended {recommended_type}: this whole shaper is shorter"
    )
    lines = [
        "## Multi-mode shaper (the loop's own modes)",
        "",
        "Each identified loop mode is shaped as an extra mode, convolved with the structural "
        "design; the shaper node shapes every extra mode with the same type, so the type is "
        f"the one, of those meeting the structural band, whose whole shaper is shortest: "
        f"{chosen} ({why}). It lasts {multimode.shaper.duration_s:.3f} s against "
        f"{structural_s:.3f} s for the structural design alone: every move ends "
        f"{multimode.shaper.duration_s - structural_s:.3f} s later.",
        "",
    ]
    rows = [
        (covered.kind, f"{covered.mode.wn_rad_s:.4f}", f"{covered.mode.zeta:.4f}",
         f"{covered.band.wn_low_rad_s:.3f} to {covered.band.wn_high_rad_s:.3f}",
         f"{100 * covered.worst_vibration:.2f} %")
        for covered in multimode.covered
    ]  # fmt: skip
    header = ("mode", "wn [rad/s]", "zeta", "band [rad/s]", "worst V in the band")
    lines += markdown_table(header, rows)
    lines.append("")
    lines += [f"- {name} set apart: {why}" for name, why in multimode.set_apart.items()]
    return [*lines, ""] if multimode.set_apart else lines


def _without_multimode_lines(
    rows: Mapping[str, Mapping[str, Any]], without: Mapping[str, Mapping[str, Any]] | None
) -> list[str]:
    """What the window would say without the multi-mode run (it opens earlier)."""
    if without is None:
        return []
    window, structural = without["unshaped"]["window_s"], without["structural_only"]
    return [
        f"Without the multi-mode run the other three would share a window from {window[0]:.3f} "
        f"s (the end of the structural shaper): there the structural design leaves "
        f"{1e3 * structural['residual_vibration_m']:.2f} mm, "
        f"{100 * structural['removed_fraction']:.1f} % removed (the loop mode still rings); "
        "the multi-mode shaper is still shaping then, so only the shared window above "
        "compares all four.",
        "",
    ]
