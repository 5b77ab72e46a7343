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
from pathlib import Path

from shaped_control.commands._shared.options import (
    add_json_option,
    add_out_option,
    add_param_option,
    add_params_file_option,
    add_settle_option,
)
from shaped_control.commands._shared.output import json_text, progress
from shaped_control.commands._shared.run_folder import check_out, new_run_folder
from shaped_control.commands.tune_pid.figures import plot_tuning
from shaped_control.commands.tune_pid.report import (
    comparison_rows,
    comparison_table,
    report_markdown,
    result_json,
    tuned_params_text,
    verdict,
)
from shaped_control.config import (
    Override,
    RunConfig,
    cli_override,
    resolve_run,
    scenario_path,
)
from shaped_control.core.controllers import PIDGains
from shaped_control.core.errors import ConfigError, require_non_negative
from shaped_control.core.metrics import DEFAULT_SETTLE_S
from shaped_control.core.tuning import (
    TuningModel,
    TuningProblem,
    compare_on_plant,
    tune_pid,
)

DEFAULT_SCENARIO = "pid_zv"
PAPER = PIDGains()  # the table's defaults are the paper's optimum: P=238, I=186, D=28


DESCRIPTION = (
    "Minimise the integral of (x1 - xd)^2 on the reduced-order model (mass 1 alone) or "
    "the full plant, subject to max |F| <= umax, with a global sample and SLSQP from "
    "several starting points; compare the optimum with the scenario's gains (the "
    "paper's P=238, I=186, D=28) on the full plant with its shaper; write a params "
    "file, a Markdown report, a figure and JSON into a new run folder."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``tune-pid``."""
    add_params_file_option(
        parser,
        "the scenario whose trajectory, plant, shaper mode and PID options are used "
        f"(a name in config/ or a params file; default {DEFAULT_SCENARIO})",
        default=DEFAULT_SCENARIO,
    )
    add_param_option(
        parser,
        "override a parameter of the scenario, e.g. -p trajectory.ramp_s=2 (repeatable); "
        "its kp, ki, kd are the baseline the optimum is compared with",
    )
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
    add_settle_option(
        parser,
        "open the comparison's residual window S s after the shaper ends "
        f"(default {DEFAULT_SETTLE_S})",
    )
    add_out_option(parser)
    add_json_option(parser, "print the result as JSON")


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
    if args.seed < 0:  # the Sobol sample's generator refuses it with a traceback
        raise ConfigError(f"--seed {args.seed}: expected a seed >= 0")
    require_non_negative("--settle-s", args.settle_s)
    check_out(Path(args.out))


def _check_params_file(path: Path) -> str:
    """Read ``path`` back as the simulator and (when ROS 2 is there) as rcl will."""
    resolve_run([path])
    if not os.environ.get("AMENT_PREFIX_PATH"):
        return "read back by the parameter table; not by rcl (no ROS 2 environment)"
    from shaped_control.nodes.spin import check_ros_arguments  # noqa: PLC0415 (rclpy: with ROS 2 only)

    check_ros_arguments(["graph", "--ros-args", "--params-file", str(path)])
    return "read back by the parameter table and by rcl"


def run(args: argparse.Namespace) -> int:
    """Tune the PID of ``args``, compare it on the full plant; write the run folder."""
    _check_options(args)
    tuning_run, file_run = _runs(args)
    scenario = file_run.scenario
    baseline = (scenario.controller.kp, scenario.controller.ki, scenario.controller.kd)
    problem = TuningProblem(tuning_run.scenario, TuningModel(args.plant))
    result = tune_pid(
        problem, baseline, starts=args.starts, samples=args.samples, seed=args.seed,
        max_iterations=args.max_iterations, progress=progress,
    )  # fmt: skip
    shaper = str(file_run.values["shaper"]["type"])
    progress(f"comparing both gain sets on the full plant with the {shaper} shaper")
    metrics = compare_on_plant(
        scenario, {"baseline": baseline, "tuned": result.gains}, settle_s=args.settle_s
    )
    label = "tune-pid" + (f"-{args.shaped}" if args.shaped else "")
    label += "-full" if args.plant == TuningModel.FULL.value else ""
    folder = new_run_folder(Path(args.out), label)
    reference = f"shaped by {args.shaped}" if args.shaped else "unshaped"
    header = (
        f"PID gains of eq. 7 (tune-pid) on the {args.plant} model against the {reference} "
        f"reference of {args.params_file}: J = {1e6 * result.cost:.4g} mm^2 s, peak |F| = "
        f"{result.peak_n:.4f} N of {result.umax_n:g} N.\n"
        "Run: ros2 run shaped_control graph --ros-args --params-file tuned.yaml"
    )
    params = folder / "tuned.yaml"
    params.write_text(tuned_params_text(file_run, result.gains, header))
    checked = _check_params_file(params)
    rows = comparison_rows(result, metrics, shaper)
    table, sentences = comparison_table(rows), verdict(result, metrics, shaper)
    figure = plot_tuning(problem, result, folder / "tune_pid.png")
    out = result_json(args, result, metrics, shaper, folder, params)
    (folder / "result.json").write_text(json_text(out) + "\n")
    text = report_markdown(
        args, problem, result, table=table, verdict=sentences, shaper=shaper, checked=checked
    )
    (folder / "report.md").write_text(text)
    if args.json:
        print(json_text(out))
        return 0
    print(table)
    print()
    print("\n".join(sentences))
    print(f"\nwritten: {folder}/ (report.md, {params.name}: {checked}, {figure.name}, result.json)")
    return 0
