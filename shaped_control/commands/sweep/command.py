"""`shaped-control sweep`: a grid or random sample over the parameter table, or a ready study.

The rows are checked first (each exactly as ``simulate -p`` checks its values), grouped into
batches that ``simulate_batch`` can run together, and run in ``-j`` worker processes with
progress on stderr. A run folder ``<out>/<UTC>-sweep-<name>/`` gets ``rows.csv``,
``rows.json``, ``summary.md`` (the worst case of every metric, with where it occurs) and
the figures; stdout gets a summary table, or with ``--json`` the document of rows.json.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from shaped_control.commands._shared.options import (
    add_param_option,
    add_params_file_option,
    add_study_outputs,
    add_workers_options,
)
from shaped_control.commands._shared.output import json_text
from shaped_control.commands._shared.run_folder import check_out, new_run_folder
from shaped_control.commands.sweep.compute import (
    MAX_BATCH_ROWS,
    Batch,
    Progress,
    batch_executor,
    batch_size,
    check_jobs,
    plan,
    run_batches,
)
from shaped_control.commands.sweep.report import (
    WINDOW_NOTE,
    mismatch_summary,
    report_markdown,
    rows_document,
    write_rows_csv,
)
from shaped_control.commands.sweep.studies import (
    DEFAULT_POINTS,
    STUDIES,
    Arm,
    from_specs,
    mismatch,
    table2,
)
from shaped_control.config import scenario_path
from shaped_control.core.errors import ConfigError, require_range
from shaped_control.core.sweep import MAX_ROWS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `shaped-control sweep`."""
    add_param_option(
        parser,
        "an axis: start:stop:count (evenly spaced, ends included), a,b,c (these values) "
        "or one value; several -p make a grid of every combination (repeatable)",
        metavar="NODE.NAME=SPEC",
    )
    add_params_file_option(
        parser,
        "base scenario (name or params file) under the axes; for --study mismatch, the "
        "base instead of pid_zv",
    )
    parser.add_argument(
        "--study", choices=sorted(STUDIES),
        help="a ready study: " + "; ".join(f"{k}: {v}" for k, v in STUDIES.items()),
    )  # fmt: skip
    parser.add_argument(
        "--points", type=int, default=None, metavar="N",
        help=f"grid points per axis of a study (table2: {DEFAULT_POINTS['table2']}, N^3 rows per "
        f"arm; mismatch: {DEFAULT_POINTS['mismatch']}, N^2 rows per shaper)",
    )  # fmt: skip
    parser.add_argument(
        "--random", type=int, default=None, metavar="N",
        help="draw N rows at random instead of a grid: ranges as start:stop (uniform), lists "
        "uniformly among their values",
    )  # fmt: skip
    parser.add_argument(
        "--seed", type=int, default=None, help="seed of --random (default 0: reproducible)"
    )
    add_workers_options(parser)
    parser.add_argument(
        "--batch-rows", type=int, default=None, metavar="N",
        help=f"rows simulated together in one batch (default: {MAX_BATCH_ROWS}, fewer only to "
        "give every job a batch)",
    )  # fmt: skip
    parser.add_argument("--name", help="name of the run folder (default: the study, or 'grid')")
    add_study_outputs(parser, "rows.json")


DESCRIPTION = (
    "Run many offline simulations over a grid or a random sample of parameters of the table "
    "(`shaped-control params`), e.g. -p plant.m1_kg=2:8:7 -p plant.k1_n_m=1:10:4 (28 rows), "
    "in batches over worker processes; every row also runs its unshaped twin for the "
    "reduction of the residual vibration. Writes rows.csv, rows.json, summary.md and figures "
    "into a run folder. " + WINDOW_NOTE
)


def _arms(args: argparse.Namespace) -> list[Arm]:
    """The arms that the arguments ask for; ConfigError for a contradiction."""
    if args.study is not None:
        if args.param or args.random is not None:
            raise ConfigError(
                f"--study {args.study} defines its own rows: leave -p and --random out"
            )
        if args.study == "table2":
            if args.params_file:
                raise ConfigError("--study table2 runs smc_zvd and pid_zv: leave --params-file out")
            return table2(args.points)
        return mismatch(args.points, args.params_file)
    if args.points is not None:
        raise ConfigError(
            "--points sizes a --study: a -p sweep gives its counts in start:stop:count"
        )
    if not args.param:
        raise ConfigError("nothing to sweep: give -p NODE.NAME=SPEC axes or --study NAME")
    base = [str(scenario_path(args.params_file))] if args.params_file else []
    name = Path(args.params_file).stem if args.params_file else "defaults"
    return [from_specs(name, base, args.param, args.random, args.seed or 0)]


def _check_numbers(args: argparse.Namespace) -> int:
    """The number of jobs (see ``check_jobs``); ConfigError for a bad number."""
    jobs = check_jobs(args.jobs, args.scheduler)
    if args.batch_rows is not None:
        require_range("--batch-rows", args.batch_rows, 1, 10_000)
    if args.random is not None:
        require_range("--random", args.random, 1, MAX_ROWS)
    elif args.seed is not None:
        raise ConfigError("--seed seeds a --random sample: give --random N too")
    if args.name is not None and (not args.name or "/" in args.name or args.name in (".", "..")):
        raise ConfigError(f"--name {args.name!r}: expected one folder name (no '/')")
    require_range("--settle-s", args.settle_s, 0.0, 3600.0)
    return jobs


def _run_in_folder(
    args: argparse.Namespace, batches: list[Batch], jobs: int, total: int
) -> tuple[Path, dict[str, list[dict[str, Any]]]]:
    """A new run folder and the records of every batch; the folder is removed if they fail.

    The executor comes first: a scheduler that does not answer is refused before a folder
    is made.
    """
    with batch_executor(jobs, args.scheduler, len(batches)) as pool:
        label = args.name or args.study or "grid"
        folder = new_run_folder(Path(args.out), f"sweep-{label}")
        print(
            f"run folder: {folder}\n{total} rows in {len(batches)} batches on "
            + (f"--scheduler {args.scheduler}" if args.scheduler else f"{jobs} job(s)"),
            file=sys.stderr,
        )
        try:
            return folder, run_batches(batches, args.settle_s, pool, Progress("sweep", total))
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            print(f"removed {folder}: the sweep did not finish", file=sys.stderr)
            raise


def run(args: argparse.Namespace) -> int:
    """Run the sweep of ``args`` in batches into a new run folder; print its summary."""
    jobs = _check_numbers(args)
    check_out(Path(args.out))  # before any row is checked or run
    arms = _arms(args)
    total = sum(len(arm.rows) for arm in arms)
    started = time.monotonic()
    checking = Progress("checking", total)
    batches, checked = [], 0
    for arm in arms:
        rows_per_batch = args.batch_rows or batch_size(total, jobs)
        done_before = checked
        batches += plan(
            arm.name, arm.base_files, arm.rows, rows_per_batch,
            lambda done, _n, base=done_before: checking.update(base + done),
        )  # fmt: skip
        checked += len(arm.rows)
    folder, records = _run_in_folder(args, batches, jobs, total)
    wall_s = time.monotonic() - started
    document = rows_document(args, arms, records)
    write_rows_csv(folder / "rows.csv", arms, records)
    (folder / "rows.json").write_text(json_text({**document, "folder": str(folder)}) + "\n")
    figures: list[Path] = []
    if not args.no_plots:
        from shaped_control.commands.sweep.figures import sweep_figures  # noqa: PLC0415 (matplotlib: with figures only)

        figures = sweep_figures(
            arms, records, folder, random=args.random is not None, study=args.study
        )
    summary = report_markdown(args, document, wall_s, figures)
    if args.study == "mismatch":
        summary += "\n" + mismatch_summary(records)
    (folder / "summary.md").write_text(summary)
    if args.json:
        print(json_text({**document, "folder": str(folder)}))
    else:
        print(summary.rstrip())
        print(f"\nwritten: {folder}/ (rows.csv, rows.json, summary.md, {len(figures)} figures)")
    return 0
