"""The report of `recommend`: the candidates' table, the Markdown and the params file."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from shaped_control.commands._shared.output import legend
from shaped_control.commands._shared.tables import markdown_table
from shaped_control.config import ROS_PARAMETERS, load_params_file, params_file_text
from shaped_control.core.recommend import Candidate, Recommendation


def shaper_section(recommendation: Recommendation) -> dict[str, Any]:
    """The params-file section of the shaper node that realises the recommendation."""
    return {"shaper": {ROS_PARAMETERS: dict(recommendation.params)}}


def recommended_params_text(recommendation: Recommendation, scenario: Path | None) -> str:
    """The params file --write writes: the shaper section, or the whole scenario with it."""
    r = recommendation
    judged = "continuous time" if r.dt_s is None else f"dt = {r.dt_s:g} s"
    header = (
        f"shaped-control recommend: {r.type}, {r.duration_s:.4f} s, worst V "
        f"{100 * r.worst_vibration:.3f} % <= {100 * r.tolerance:g} % over wn "
        f"{r.band.wn_low_rad_s:g}..{r.band.wn_high_rad_s:g} rad/s, zeta "
        f"{r.band.zeta_low:g}..{r.band.zeta_high:g} ({judged})\n"
    )
    sections: dict[str, Any] = {}
    if scenario is not None:
        header += f"the scenario {scenario} with its shaper section replaced\n"
        loaded = load_params_file(scenario)
        sections = {k: v for k, v in loaded.items() if k not in ("shaper", "/shaper")}
    sections.update(shaper_section(r))
    return params_file_text(sections, header)


def percent(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{100 * value:.3f}"


#: What the columns of the candidates' table mean, printed under it.
CANDIDATE_COLUMNS = {
    "*": "the type recommended",
    "worst V": "the largest residual vibration over the band's frequencies and dampings",
    "meets": "whether worst V is within the tolerance",
    "searched": "the designs of the type tried (its best is shown)",
    "design": "the best design: wn [rad/s], zeta, Vtol (the design tolerance of EI and "
    "SI), order (zvdn), width and spread (SI's band of wn, relative, and of zeta)",
}


def _design_text(candidate: Candidate) -> str:
    """The design of a candidate in a few words (what differs from the band's middle)."""
    params = candidate.params
    if not params:
        return candidate.note
    words = [f"wn {params['wn_rad_s']:.4g}", f"zeta {params['zeta']:.4g}"]
    for key, label in (("tolerance", "Vtol"), ("order", "order"), ("si_width", "width"),
                       ("si_zeta_spread", "spread")):  # fmt: skip
        if key in params:
            words.append(f"{label} {params[key]:.4g}")
    return ", ".join(words)


def candidates_table(recommendation: Recommendation) -> str:
    """One line per type: its best design, duration, worst V and whether it meets."""
    head = (
        f"{'type':<6} {'duration [s]':>12} {'worst V [%]':>11} {'meets':>5} {'searched':>8}  design"
    )
    lines = [head, "-" * len(head)]
    for c in recommendation.candidates:
        duration = "-" if not math.isfinite(c.duration_s) else f"{c.duration_s:.4f}"
        mark = "*" if c.type == recommendation.type else " "
        lines.append(
            f"{c.type + mark:<6} {duration:>12} {percent(c.worst_vibration):>11} "
            f"{'yes' if c.meets else 'no':>5} {c.designs_searched:>8}  {_design_text(c)}"
        )
    return "\n".join([*lines, "", legend(CANDIDATE_COLUMNS)])


def summary_line(recommendation: Recommendation) -> str:
    """The recommendation in one sentence."""
    r = recommendation
    judged = "continuous time" if r.dt_s is None else f"realised at dt = {r.dt_s:g} s"
    return (
        f"recommended: {r.type} ({_design_text(next(c for c in r.candidates if c.type == r.type))}"
        f"), {r.duration_s:.4f} s, worst V {100 * r.worst_vibration:.3f} % <= "
        f"{100 * r.tolerance:g} % over wn {r.band.wn_low_rad_s:g}..{r.band.wn_high_rad_s:g} "
        f"rad/s, zeta {r.band.zeta_low:g}..{r.band.zeta_high:g} ({judged})"
    )


def report_markdown(recommendation: Recommendation, figure: str, written: Path | None) -> str:
    """The Markdown report of the run folder."""
    r = recommendation
    lines = [
        "# Shaper recommendation",
        "",
        summary_line(r) + ".",
        "",
        f"Band: wn {r.band.wn_low_rad_s:g} to {r.band.wn_high_rad_s:g} rad/s, zeta "
        f"{r.band.zeta_low:g} to {r.band.zeta_high:g}; tolerance {100 * r.tolerance:g} %.",
        "Each type is designed over its own design space (design wn across the band, design "
        "zeta at the band's ends and middle, EI and SI design tolerances at or below the "
        "tolerance, zvdn orders 3 to 20); the table shows the shortest design of each type "
        "that meets the tolerance (else the one with the least worst V). Worst V is the "
        "largest over the band's frequencies and dampings"
        + ("." if r.dt_s is None else f", of the shaper realised at dt = {r.dt_s:g} s."),
        "",
        "```",
        candidates_table(r),
        "```",
        "",
        f"![sensitivity over the band]({figure})",
        "",
        "Impulses of the recommended shaper:",
        "",
        *markdown_table(
            ("time [s]", "amplitude"),
            [(f"{t:.6f}", f"{a:.6f}") for t, a in zip(r.shaper.times_s, r.shaper.amplitudes,
                                                      strict=True)],
        ),
        "",
        "Shaper node parameters: "
        + ", ".join(f"`{k}: {v}`" for k, v in r.params.items()) + ".",
    ]  # fmt: skip
    if written is not None:
        lines += ["", f"Params file written: `{written}`."]
    return "\n".join(lines) + "\n"
