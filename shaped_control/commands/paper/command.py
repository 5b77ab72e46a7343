"""`shaped-control paper`: the paper's scenario matrix run, and each of its claims checked."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from shaped_control.commands._shared.options import (
    add_json_option,
    add_out_option,
    add_param_option,
    add_settle_option,
)
from shaped_control.commands._shared.output import json_text
from shaped_control.commands._shared.run_folder import (
    check_graph_files,
    check_out,
    new_run_folder,
)
from shaped_control.commands.paper.compute import (
    GROUP_TITLES,
    GROUPS,
    PaperRun,
    PlannedRun,
    claims_for,
    graph_runs,
    judge,
    largest_difference,
    measure,
    plan,
    simulate_all,
    window_flips,
)
from shaped_control.commands.paper.figures import write_figures
from shaped_control.commands.paper.report import claims_table, placement_line, report_markdown
from shaped_control.commands.run.compute import GRAPH_ENGINE
from shaped_control.core.errors import require_non_negative

DESCRIPTION = (
    "Run the paper's scenario matrix (PID and SMC with no shaping, ZV and ZVD; SMC + ZVD "
    "at the ends of Table II; the unshaped SMC over lambda) over the ROS 2 node graph "
    "in lockstep, recording each run, and check each of the paper's claims against "
    "numbers computed from the runs: holds, holds only against the shaped reference, "
    "or does not hold. Writes report.md, report.json, figures in the manner of Figs. "
    "6-12 and the bags into a new run folder."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``paper``."""
    parser.add_argument(
        "--offline", action="store_true",
        help="run the matrix through the offline simulator (seconds; the graph's lockstep "
        "runs equal it to about 1e-13) instead of the recorded ROS 2 graph (minutes)",
    )  # fmt: skip
    parser.add_argument(
        "--group", action="append", choices=list(GROUPS), metavar="GROUP",
        help="run only this comparison group (repeatable; default: all): "
        + "; ".join(f"{g}: {t}" for g, t in GROUP_TITLES.items()),
    )  # fmt: skip
    add_param_option(
        parser,
        "set a parameter on every run, e.g. -p plant.duration_s=6 (not one the matrix "
        "varies, nor the mode)",
    )
    add_out_option(parser, "parent of the run folder (default: runs)")
    add_json_option(parser, "print report.json to stdout")
    add_settle_option(parser)


def run(args: argparse.Namespace) -> int:
    """Run the matrix of ``args``, check the claims, write the run folder; print the verdicts."""
    require_non_negative("settle_s", args.settle_s, "the residual window")
    groups = list(dict.fromkeys(args.group or GROUPS))
    runs = plan(groups, args.param)
    if not args.offline:
        check_graph_files([run.path for run in runs])
    check_out(Path(args.out))
    if not args.offline:
        print(f"checking the matrix offline first ({len(runs)} runs):", file=sys.stderr)
    folder, result = _run_matrix(args, groups, runs)
    signals = {name: outcome.signals for name, outcome in result.outcomes.items()}
    lambdas = {r.case.name: r.smc_lambda for r in runs}
    figures = write_figures(folder, signals, result.metrics, lambdas)
    (folder / "report.md").write_text(report_markdown(result, figures))
    as_json = result.to_dict()
    (folder / "report.json").write_text(json_text(as_json) + "\n")
    if args.json:
        print(json_text(as_json))
        return 0
    print(claims_table(list(result.findings), result.flips))
    print(placement_line(result))
    if result.graph_vs_offline is not None:
        print(f"graph vs offline simulator: largest difference {result.graph_vs_offline:.1e}")
    print(f"\nwritten: {folder}/ (report.md, report.json, {len(figures)} figures"
          + ("" if args.offline else ", one bag per run") + ")")  # fmt: skip
    return 0


def _run_matrix(
    args: argparse.Namespace, groups: Sequence[str], runs: Sequence[PlannedRun]
) -> tuple[Path, PaperRun]:
    """The matrix run offline, then (unless ``--offline``) over the graph; its findings."""
    offline = simulate_all(runs)
    offline_metrics = measure({n: o.signals for n, o in offline.items()}, groups, args.settle_s)
    folder = new_run_folder(Path(args.out), "paper-claims" + ("-offline" if args.offline else ""))
    engine = "offline simulator" if args.offline else GRAPH_ENGINE
    print(f"run folder: {folder}\nengine: {engine}", file=sys.stderr)
    outcomes = offline if args.offline else graph_runs(runs, folder, args.settle_s)
    metrics = (
        offline_metrics
        if args.offline
        else measure({n: o.signals for n, o in outcomes.items()}, groups, args.settle_s)
    )
    result = PaperRun(
        engine=engine,
        settle_s=args.settle_s,
        overrides=tuple(args.param),
        runs=tuple(runs),
        outcomes=outcomes,
        metrics=metrics,
        findings=tuple(judge(metrics, runs)),
        left_out=tuple(claims_for(groups)[1]),
        graph_vs_offline=None if args.offline else largest_difference(metrics, offline_metrics),
        flips=window_flips(
            {n: o.signals for n, o in outcomes.items()}, groups, args.settle_s, runs
        ),
    )
    return folder, result
