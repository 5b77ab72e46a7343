"""`shaped-control tune-pid`: the paper's eq. 7 solved, compared with the baseline gains.

The gains are tuned on the reduced-order model (or the full plant with ``--plant full``)
against the unshaped reference (or the shaped one with ``--shaped TYPE``, the paper's first
suggested refinement), then both gain sets run on the full plant with the params file's
shaper, so that the report says what the tuned gains do to the hidden mode. The run folder
``<out>/<UTC>-tune-pid[-TYPE][-full]/`` holds ``tuned.yaml`` (a params file the graph
accepts), ``report.md``, ``tune_pid.png`` and ``result.json``.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from shaped_control.config import (
    ROS_PARAMETERS,
    Override,
    RunConfig,
    cli_override,
    resolve_run,
    scenario_path,
)
from shaped_control.core.controllers import PIDGains
from shaped_control.core.errors import ConfigError, require_non_negative
from shaped_control.core.metrics import DEFAULT_SETTLE_S, Metrics
from shaped_control.core.tuning import (
    GAIN_BOUNDS,
    TuningModel,
    TuningProblem,
    TuningResult,
    compare_on_plant,
    tune_pid,
)
from shaped_control.main_job import new_run_folder
from shaped_control.report import json_text

DEFAULT_SCENARIO = "pid_zv"
PAPER = PIDGains()  # the table's defaults are the paper's optimum: P=238, I=186, D=28
_NAMES = ("kp", "ki", "kd")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``tune-pid``."""
    parser.add_argument(
        "--params-file", metavar="SCENARIO", default=DEFAULT_SCENARIO,
        help="the scenario whose trajectory, plant, shaper mode and PID options are used "
        f"(a name in config/ or a params file; default {DEFAULT_SCENARIO})",
    )  # fmt: skip
    parser.add_argument(
        "-p", "--param", action="append", default=[], metavar="NODE.NAME=VALUE",
        help="override a parameter of the scenario, e.g. -p trajectory.ramp_s=2 (repeatable); "
        "its kp, ki, kd are the baseline the optimum is compared with",
    )  # fmt: skip
    parser.add_argument(
        "--shaped", metavar="TYPE",
        help="tune against the reference shaped by TYPE (zv, zvd, ...; the scenario's wn and "
        "zeta) instead of the unshaped one; the params file then sets shaper.type TYPE",
    )  # fmt: skip
    parser.add_argument(
        "--plant", choices=[m.value for m in TuningModel], default=TuningModel.REDUCED.value,
        help="tune on the reduced-order model (mass 1 alone, eq. 6: the paper's) or on the "
        "full two-mass plant (default reduced)",
    )  # fmt: skip
    parser.add_argument(
        "--starts", type=int, default=4, metavar="N",
        help="local searches: from the baseline gains and from the N-1 best distinct points "
        "of the global sample (default 4)",
    )  # fmt: skip
    parser.add_argument(
        "--samples", type=int, default=256, metavar="N",
        help="gains of the global (Sobol) sample, simulated in one batch (default 256)",
    )  # fmt: skip
    parser.add_argument(
        "--max-iterations", type=int, default=60, metavar="N",
        help="SLSQP iterations per local search at most (default 60)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="seed of the global sample")
    parser.add_argument(
        "--settle-s", type=float, default=DEFAULT_SETTLE_S, metavar="S",
        help="open the comparison's residual window S s after the shaper ends "
        f"(default {DEFAULT_SETTLE_S})",
    )  # fmt: skip
    parser.add_argument("--out", default="runs", help="parent of the run folder (default: runs)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _runs(args: argparse.Namespace) -> tuple[RunConfig, RunConfig]:
    """The run the gains are tuned on, and the run of the params file to be written."""
    files = [scenario_path(args.params_file)]
    overrides = [cli_override(text) for text in args.param]
    pid = Override("controller", "type", "pid")
    written = [pid] + ([Override("shaper", "type", args.shaped)] if args.shaped else [])
    target = Override("shaper", "type", args.shaped or "none")
    return resolve_run(files, [*overrides, pid, target]), resolve_run(files, [*overrides, *written])


def _check_options(args: argparse.Namespace) -> None:
    if args.starts < 1:
        raise ConfigError(f"--starts {args.starts}: expected at least 1 local search")
    if args.max_iterations < 1:
        raise ConfigError(f"--max-iterations {args.max_iterations}: expected at least 1")
    if args.samples < 1:
        raise ConfigError(f"--samples {args.samples}: expected at least 1 sample")
    require_non_negative("--settle-s", args.settle_s)
    out = Path(args.out)
    blocked = next((p for p in (out, *out.parents) if p.exists() and not p.is_dir()), None)
    if blocked is not None:
        raise ConfigError(f"--out {str(out)!r}: {str(blocked)!r} is a file, not a folder")


def params_text(run: RunConfig, gains: tuple[float, float, float], header: str) -> str:
    """The params file of ``run`` with the PID set to ``gains``: what the graph reads."""
    sections: dict[str, Any] = {
        name: {ROS_PARAMETERS: dict(section[ROS_PARAMETERS])}
        for name, section in run.sections.items()
    }
    controller = sections.setdefault("controller", {ROS_PARAMETERS: {}})[ROS_PARAMETERS]
    controller.update(type="pid", **dict(zip(_NAMES, map(float, gains), strict=True)))
    shaper = sections.setdefault("shaper", {ROS_PARAMETERS: {}})[ROS_PARAMETERS]
    shaper["type"] = run.values["shaper"]["type"]
    comment = "".join(f"# {line}\n" for line in header.splitlines())
    return comment + yaml.safe_dump(sections, sort_keys=False, default_flow_style=False)


def _check_params_file(path: Path) -> str:
    """Read ``path`` back as the simulator and (when ROS 2 is there) as rcl will."""
    resolve_run([path])
    if not os.environ.get("AMENT_PREFIX_PATH"):
        return "read back by the parameter table; not by rcl (no ROS 2 environment)"
    from shaped_control.nodes.spin import check_ros_arguments

    check_ros_arguments(["graph", "--ros-args", "--params-file", str(path)])
    return "read back by the parameter table and by rcl"


def _gains_text(gains: tuple[float, float, float]) -> str:
    return ", ".join(f"{n}={g:.4g}" for n, g in zip(_NAMES, gains, strict=True))


def _table(result: TuningResult, metrics: dict[str, Metrics], shaper: str) -> list[tuple]:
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


def _format_table(rows: list[tuple]) -> str:
    width = max(len(r[0]) for r in rows)
    lines = [f"{'':{width}}  {'baseline':>10}  {'tuned':>10}", "-" * (width + 24)]
    lines += [f"{label:{width}}  {a:>10}  {b:>10}" for label, a, b in rows]
    return "\n".join(lines)


def _verdict(result: TuningResult, metrics: dict[str, Metrics], shaper: str) -> list[str]:
    """The honest comparison, in sentences with the numbers."""
    base, tuned = metrics["baseline"], metrics["tuned"]
    ratio = result.baseline_cost / result.cost if result.cost > 0 else float("inf")
    limit = "active" if result.limit_active else "not active"
    lines = [
        f"optimum: {_gains_text(result.gains)}: J = {1e6 * result.cost:.2f} mm^2 s, peak "
        f"|F| = {result.peak_n:.2f} N of {result.umax_n:g} N (the limit is {limit})",
        f"baseline {_gains_text(result.baseline)}: J = {1e6 * result.baseline_cost:.2f} mm^2 s "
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


def _plot(problem: TuningProblem, result: TuningResult, path: Path) -> Path:
    """Response and force of both gain sets on the model, convergence, cost landscape."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traces = problem.evaluate(np.array([result.baseline, result.gains]), record=True)
    assert traces.x1 is not None and traces.command_n is not None
    t, xd = problem.t_s, problem.reference[:, 0]
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    (ax_e, ax_c), (ax_u, ax_l) = axes
    for column, label in enumerate(("baseline", "tuned")):
        ax_e.plot(t, 1e3 * (traces.x1[:, column] - xd), label=label, linewidth=0.9)
        ax_u.plot(t, traces.command_n[:, column], label=label, linewidth=0.8)
    for sign in (1, -1):
        ax_u.axhline(sign * result.umax_n, color="k", linestyle="--", linewidth=0.8)
    ax_e.set_ylabel(f"x1 - xd on the {problem.model.value} model [mm]")
    ax_e.set_title("Tracking error (the integrand of eq. 7)")
    ax_u.set_ylabel("force F [N] (limit dashed)")
    ax_u.set_xlabel("time [s]")
    for start in result.starts:
        ax_c.semilogy(start.history, marker=".", label=_gains_text(start.start))
    ax_c.set_xlabel("SLSQP iteration")
    ax_c.set_ylabel("cost J [m^2 s]")
    ax_c.set_title("J at each SLSQP iterate (below the optimum: the limit broken)")
    ax_c.legend(fontsize="x-small")
    feasible = result.sample_peak_n <= result.umax_n
    cost = np.log10(np.clip(result.sample_cost, 1e-300, 1e300))
    points = ax_l.scatter(result.samples[feasible, 0], result.samples[feasible, 2],
                          c=cost[feasible], s=12, cmap="viridis")  # fmt: skip
    ax_l.scatter(result.samples[~feasible, 0], result.samples[~feasible, 2], marker="x", s=8,
                 color="0.7", label=f"peak > {result.umax_n:g} N")  # fmt: skip
    ax_l.plot(*result.baseline[::2], "s", color="tab:orange", label="baseline")
    ax_l.plot(*result.gains[::2], "*", color="tab:red", markersize=14, label="optimum")
    ax_l.set_xscale("log")
    ax_l.set_yscale("log")
    ax_l.set_xlim(*GAIN_BOUNDS[0])
    ax_l.set_ylim(*GAIN_BOUNDS[2])
    ax_l.set_xlabel("kp [N/m]")
    ax_l.set_ylabel("kd [N s/m]")
    ax_l.set_title("Global sample (all ki): cost where the force limit holds")
    ax_l.legend(fontsize="x-small", loc="lower right")
    fig.colorbar(points, ax=ax_l, label="log10 J [m^2 s]")
    for ax in (ax_e, ax_u, ax_c, ax_l):
        ax.grid(True, alpha=0.3)
    ax_e.legend(fontsize="small")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _markdown(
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
    starts = [
        "| start (kp, ki, kd) | end (kp, ki, kd) | J [mm^2 s] | peak [N] | iterations | SLSQP |",
        "|---|---|---|---|---|---|",
    ] + [
        f"| {_gains_text(s.start)} | {_gains_text(s.end)} | {1e6 * s.cost:.3f} | "
        f"{s.peak_n:.3f} | {s.iterations} | {s.message} |"
        for s in result.starts
    ]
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
        *starts,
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


def run_tune_pid(args: argparse.Namespace) -> int:
    """Handler of `shaped-control tune-pid`."""
    _check_options(args)
    tuning_run, file_run = _runs(args)
    scenario = file_run.scenario
    baseline = (scenario.controller.kp, scenario.controller.ki, scenario.controller.kd)
    problem = TuningProblem(tuning_run.scenario, TuningModel(args.plant))
    result = tune_pid(
        problem, baseline, starts=args.starts, samples=args.samples, seed=args.seed,
        max_iterations=args.max_iterations, progress=_say,
    )  # fmt: skip
    shaper = str(file_run.values["shaper"]["type"])
    _say(f"comparing both gain sets on the full plant with the {shaper} shaper")
    metrics = compare_on_plant(
        scenario, {"baseline": baseline, "tuned": result.gains}, settle_s=args.settle_s
    )
    label = "tune-pid" + (f"-{args.shaped}" if args.shaped else "")
    label += "-full" if args.plant == TuningModel.FULL.value else ""
    folder = new_run_folder(Path(args.out), label)
    reference = f"shaped by {args.shaped}" if args.shaped else "unshaped"
    header = (
        f"PID gains of eq. 7 (tune-pid) on the {args.plant} model against the {reference} "
        f"reference of {args.params_file}: J = {result.cost:.6g} m^2 s, peak |F| = "
        f"{result.peak_n:.4f} N of {result.umax_n:g} N.\n"
        "Run: ros2 run shaped_control graph --ros-args --params-file tuned.yaml"
    )
    params = folder / "tuned.yaml"
    params.write_text(params_text(file_run, result.gains, header))
    checked = _check_params_file(params)
    rows = _table(result, metrics, shaper)
    table, verdict = _format_table(rows), _verdict(result, metrics, shaper)
    figure = _plot(problem, result, folder / "tune_pid.png")
    out = {
        "gains": dict(zip(_NAMES, result.gains, strict=True)),
        "cost_m2_s": result.cost,
        "peak_n": result.peak_n,
        "umax_n": result.umax_n,
        "limit_active": result.limit_active,
        "model": args.plant,
        "reference": reference,
        "baseline": {
            "gains": dict(zip(_NAMES, result.baseline, strict=True)),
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
    (folder / "result.json").write_text(json_text(out) + "\n")
    text = _markdown(
        args, problem, result, table=table, verdict=verdict, shaper=shaper, checked=checked
    )
    (folder / "report.md").write_text(text)
    if args.json:
        print(json_text(out))
        return 0
    print(table)
    print()
    print("\n".join(verdict))
    print(f"\nwritten: {folder}/ (report.md, {params.name}: {checked}, {figure.name}, result.json)")
    return 0
