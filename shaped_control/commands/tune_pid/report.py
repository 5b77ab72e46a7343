"""The report of `tune-pid`: the table, the verdict, the Markdown and the params file."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

from shaped_control.commands._shared.tables import markdown_table
from shaped_control.config import (
    ROS_PARAMETERS,
    RunConfig,
    params_file_text,
)
from shaped_control.core.metrics import Metrics
from shaped_control.core.tuning import (
    TuningModel,
    TuningProblem,
    TuningResult,
)

#: The PID gains, in the order of every gain triple.
NAMES = ("kp", "ki", "kd")


def tuned_params_text(run: RunConfig, gains: tuple[float, float, float], header: str) -> str:
    """The params file of ``run`` with the PID set to ``gains``: what the graph reads."""
    sections: dict[str, Any] = {
        name: {ROS_PARAMETERS: dict(section[ROS_PARAMETERS])}
        for name, section in run.sections.items()
    }
    controller = sections.setdefault("controller", {ROS_PARAMETERS: {}})[ROS_PARAMETERS]
    controller.update(type="pid", **dict(zip(NAMES, map(float, gains), strict=True)))
    shaper = sections.setdefault("shaper", {ROS_PARAMETERS: {}})[ROS_PARAMETERS]
    shaper["type"] = run.values["shaper"]["type"]
    return params_file_text(sections, header)


def gains_text(gains: tuple[float, float, float]) -> str:
    return ", ".join(f"{n}={g:.4g}" for n, g in zip(NAMES, gains, strict=True))


def comparison_rows(result: TuningResult, metrics: dict[str, Metrics], shaper: str) -> list[tuple]:
    """Rows (label, baseline, tuned) of the summary; numbers already formatted."""
    base, tuned = metrics["baseline"], metrics["tuned"]

    def both(get: Any, scale: float = 1.0, digits: int = 3) -> tuple[str, str]:
        return f"{scale * get(base):.{digits}f}", f"{scale * get(tuned):.{digits}f}"

    return [
        ("kp [N/m]", f"{result.baseline[0]:.4g}", f"{result.gains[0]:.4g}"),
        ("ki [N/(m s)]", f"{result.baseline[1]:.4g}", f"{result.gains[1]:.4g}"),
        ("kd [N s/m]", f"{result.baseline[2]:.4g}", f"{result.gains[2]:.4g}"),
        ("cost J [mm^2 s]", f"{1e6 * result.baseline_cost:.2f}", f"{1e6 * result.cost:.2f}"),
        ("peak |F| on the model [N]", f"{result.baseline_peak_n:.3f}", f"{result.peak_n:.3f}"),
        (f"full plant + {shaper}: m1 rms vs raw [mm]", *both(lambda m: m.m1.rms_error, 1e3)),
        ("  m1 rms vs shaped [mm]", *both(lambda m: m.m1.rms_error_shaped, 1e3)),
        ("  m2 residual |x2-x1| [mm]", *both(lambda m: m.residual.residual_vibration, 1e3)),
        ("  m2 residual |x2-target| [mm]", *both(lambda m: m.residual.residual_deviation, 1e3)),
        ("  peak |u| [N]", *both(lambda m: m.effort.peak)),
        ("  saturated [%]", *both(lambda m: m.effort.saturated_fraction, 100.0)),
    ]


def comparison_table(rows: list[tuple]) -> str:
    width = max(len(r[0]) for r in rows)
    lines = [f"{'':{width}}  {'baseline':>10}  {'tuned':>10}", "-" * (width + 24)]
    lines += [f"{label:{width}}  {a:>10}  {b:>10}" for label, a, b in rows]
    return "\n".join(lines)


def verdict(result: TuningResult, metrics: dict[str, Metrics], shaper: str) -> list[str]:
    """The honest comparison, in sentences with the numbers."""
    base, tuned = metrics["baseline"], metrics["tuned"]
    ratio = result.baseline_cost / result.cost if result.cost > 0 else float("inf")
    limit = "active" if result.limit_active else "not active"
    lines = [
        f"optimum: {gains_text(result.gains)}: J = {1e6 * result.cost:.2f} mm^2 s, peak "
        f"|F| = {result.peak_n:.2f} N of {result.umax_n:g} N (the limit is {limit})",
        f"baseline {gains_text(result.baseline)}: J = {1e6 * result.baseline_cost:.2f} mm^2 s "
        f"({ratio:.1f} x the optimum's), peak |F| = {result.baseline_peak_n:.2f} N",
    ]
    before = base.residual.residual_vibration
    after = tuned.residual.residual_vibration
    change = 100.0 * (1.0 - after / before) if before > 0 else 0.0
    lines.append(
        f"on the full plant with {shaper}: residual vibration of m2 {1e3 * after:.2f} mm with "
        f"the tuned gains against {1e3 * before:.2f} mm with the baseline ({change:.0f} % "
        f"{'less' if change >= 0 else 'more'}), peak |u| {tuned.effort.peak:.1f} N against "
        f"{base.effort.peak:.1f} N"
    )
    return lines


def _starts_table(result: TuningResult) -> list[str]:
    """The local searches, one row each: where each started and ended, and how."""
    return markdown_table(
        ("start (kp, ki, kd)", "end (kp, ki, kd)", "J [mm^2 s]", "peak [N]", "iterations",
         "SLSQP"),
        [(gains_text(s.start), gains_text(s.end), f"{1e6 * s.cost:.3f}", f"{s.peak_n:.3f}",
          s.iterations, s.message) for s in result.starts],
    )  # fmt: skip


def report_markdown(
    args: argparse.Namespace,
    problem: TuningProblem,
    result: TuningResult,
    *,
    table: str,
    verdict: list[str],
    shaper: str,
    checked: str,
) -> str:
    """The run folder's report: the problem, the table, the sentences, the searches."""
    reference = "the unshaped reference"
    if args.shaped:
        reference = f"the reference shaped by {args.shaped}"
    model = {
        TuningModel.REDUCED: "the reduced-order model (mass 1 alone, eq. 6)",
        TuningModel.FULL: "the full two-mass plant",
    }[problem.model]
    return "\n".join([
        "# tune-pid: the paper's eq. 7",
        "",
        f"Scenario `{args.params_file}`{''.join(f' `-p {p}`' for p in args.param)}. "
        f"Minimised J = dt * sum_k (x1(t_k) - xd(t_k))^2 over the {len(problem.t_s)} samples "
        f"of {reference} (0 to {problem.t_s[-1] + problem.dt_s:.3f} s, dt = {problem.dt_s:g} s), "
        f"on {model}, simulated exactly (zero-order hold) with "
        f"the graph's discrete PID, subject to max |F| <= {result.umax_n:g} N (the command "
        "before any clamp). Global stage: "
        f"{len(result.samples)} Sobol samples of kp, ki, kd in log space; then SLSQP from "
        f"{len(result.starts)} points; {result.evaluations} candidate runs in "
        f"{result.batches} batches.",
        "",
        "```",
        table,
        "```",
        "",
        *[f"- {line}" for line in verdict],
        "",
        f"The comparison runs both gain sets on the full two-mass plant with the {shaper} "
        f"shaper (the params file's), residual window opening {args.settle_s:g} s after it.",
        "",
        "## Local searches",
        "",
        *_starts_table(result),
        "",
        "## Files",
        "",
        f"- `tuned.yaml`: the scenario with the tuned gains ({checked}); run it with "
        "`shaped-control run <this folder>/tuned.yaml` or `ros2 run shaped_control graph "
        "--ros-args --params-file tuned.yaml`",
        "- `tune_pid.png`: response and force on the model, convergence, cost landscape",
        "- `result.json`: everything above, machine-readable",
        "",
        "![tune-pid](tune_pid.png)",
        "",
    ])  # fmt: skip


def result_json(  # noqa: PLR0917 (the report's inputs, named at the call)
    args: argparse.Namespace,
    result: TuningResult,
    metrics: Mapping[str, Metrics],
    shaper: str,
    folder: Path,
    params: Path,
) -> dict[str, Any]:
    """``result.json``: the optimum, the baseline, the searches and the comparison."""
    return {
        "gains": dict(zip(NAMES, result.gains, strict=True)),
        "cost_m2_s": result.cost,
        "peak_n": result.peak_n,
        "umax_n": result.umax_n,
        "limit_active": result.limit_active,
        "model": args.plant,
        "reference": f"shaped by {args.shaped}" if args.shaped else "unshaped",
        "baseline": {
            "gains": dict(zip(NAMES, result.baseline, strict=True)),
            "cost_m2_s": result.baseline_cost,
            "peak_n": result.baseline_peak_n,
        },
        "starts": [asdict(s) for s in result.starts],  # cost in m^2 s, peak_n in N
        "comparison": {
            "shaper": shaper,
            "settle_s": args.settle_s,
            "runs": {name: m.to_dict() for name, m in metrics.items()},
        },
        "evaluations": result.evaluations,
        "folder": str(folder),
        "params_file": str(params),
    }
