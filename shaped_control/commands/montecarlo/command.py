"""`shaped-control montecarlo`: the residual vibration's distribution over random plants.

Draws plants around the nominal of a scenario (each of the six plant parameters within
+-share), runs each under every ``--shapers`` type (designed for the nominal plant) in
batches over ``-j`` worker processes or a Dask cluster (``--scheduler``), with progress on
stderr. A run folder ``<out>/<UTC>-montecarlo/`` gets ``rows.csv``, ``montecarlo.json``,
``summary.md`` and ``cdf.png``; stdout gets the summary, or with ``--json`` the document.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import time
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np

from shaped_control.commands._shared.options import (
    add_param_option,
    add_params_file_option,
    add_study_outputs,
    add_workers_options,
    shaper_names,
)
from shaped_control.commands._shared.output import json_text
from shaped_control.commands._shared.run_folder import check_out, new_run_folder
from shaped_control.commands.montecarlo.compute import (
    COLUMNS,
    PARAMETERS,
    RESIDUAL,
    Job,
    draw_plants,
    jobs,
    run_plants,
    type_summary,
)
from shaped_control.commands.montecarlo.report import summary_markdown, write_rows_csv
from shaped_control.commands.sweep.compute import (
    Progress,
    batch_executor,
    check_jobs,
    completed_calls,
)
from shaped_control.config import cli_override, resolve_run, scenario_path
from shaped_control.core.errors import ConfigError, require_range

#: Most rows of one study (plants x shaper types).
MAX_ROWS = 10_000_000
DEFAULT_ROWS = 100_000
DEFAULT_SHARE = 0.2
DEFAULT_SHAPERS = "none,zv,zvd"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `shaped-control montecarlo`."""
    add_params_file_option(parser, "base scenario (name or params file)", default="pid_zv")
    add_param_option(parser, "an override of the base scenario (repeatable; not the drawn plant)")
    parser.add_argument(
        "--shapers", default=DEFAULT_SHAPERS, metavar="A,B",
        help=f"shaper types, each run on every plant (default {DEFAULT_SHAPERS}; of "
        f"{', '.join(shaper_names())})",
    )  # fmt: skip
    parser.add_argument(
        "--rows", type=int, default=DEFAULT_ROWS, metavar="N",
        help=f"rows in all: plants x shaper types, at least N (default {DEFAULT_ROWS})",
    )  # fmt: skip
    parser.add_argument(
        "--share", type=float, default=DEFAULT_SHARE, metavar="S",
        help=f"each plant parameter drawn uniformly within +-S of nominal, 0 <= S < 1 "
        f"(default {DEFAULT_SHARE:g}: +-{100 * DEFAULT_SHARE:g} %%)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="seed of the draw (default 0)")
    add_workers_options(parser)
    add_study_outputs(parser, "montecarlo.json")


DESCRIPTION = (
    "A Monte Carlo robustness study: random plants around a scenario's nominal (both masses, "
    "springs and dampers, each within +-share), every plant run offline under each shaper "
    "type designed for the nominal plant. Prints, per shaper type, the quantiles of the "
    "residual vibration and which parameters drive the worst cases; writes rows.csv, "
    "montecarlo.json, summary.md and cdf.png into a run folder."
)


def _checked(args: argparse.Namespace) -> tuple[int, list[str], list[str], list[float]]:
    """Workers, shaper types, base files and the nominal plant; ConfigError if bad."""
    workers = check_jobs(args.jobs, args.scheduler)
    require_range("--rows", args.rows, 1, MAX_ROWS)
    if not (math.isfinite(args.share) and 0.0 <= args.share < 1.0):
        raise ConfigError(f"--share {args.share}: expected 0 <= S < 1 (a share of nominal)")
    require_range("--seed", args.seed, 0, 2**63 - 1)
    require_range("--settle-s", args.settle_s, 0.0, 3600.0)
    shapers = list(dict.fromkeys(name.strip() for name in args.shapers.split(",")))
    unknown = [name for name in shapers if name not in shaper_names()]
    if unknown:
        raise ConfigError(
            f"--shapers {args.shapers}: {unknown[0]!r} is no shaper type "
            f"(expected some of {', '.join(shaper_names())})"
        )
    drawn = [text for text in args.param if text.partition("=")[0] in _drawn_keys()]
    if drawn:
        raise ConfigError(f"-p {drawn[0]}: the study draws this parameter; leave it out")
    base = [str(scenario_path(args.params_file))]
    nominal: list[float] = []
    for shaper in shapers:  # every scenario resolves, as simulate -p would check it
        overrides = [cli_override(t) for t in (*args.param, f"shaper.type={shaper}")]
        nominal = [float(resolve_run(base, overrides).values["plant"][p]) for p in PARAMETERS]
    return workers, shapers, base, nominal


def _drawn_keys() -> set[str]:
    return {f"{node}{name}" for name in PARAMETERS for node in ("plant.", "")}


def run(args: argparse.Namespace) -> int:
    """Run the study of ``args`` into a new run folder; print its summary."""
    workers, shapers, base, nominal = _checked(args)
    check_out(Path(args.out))
    plants = draw_plants(nominal, math.ceil(args.rows / len(shapers)), args.share, args.seed)
    batches = jobs(shapers, len(plants))
    where = f"--scheduler {args.scheduler}" if args.scheduler else f"{workers} job(s)"
    with batch_executor(workers, args.scheduler, len(batches)) as pool:  # before the folder
        folder = new_run_folder(Path(args.out), "montecarlo")
        print(
            f"run folder: {folder}\n{len(plants) * len(shapers)} rows in {len(batches)} "
            f"batches on {where}",
            file=sys.stderr,
        )
        started = time.monotonic()  # the rows' time: a cluster's start is not counted
        try:
            results = _run(args, base, plants, shapers, batches, pool)
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            print(f"removed {folder}: the study did not finish", file=sys.stderr)
            raise
    wall_s = time.monotonic() - started
    deviations = plants / np.asarray(nominal) - 1.0
    document = {
        "study": {
            "params_file": args.params_file, "overrides": list(args.param),
            "rows": len(plants) * len(shapers), "plants": len(plants), "share": args.share,
            "seed": args.seed, "nominal": dict(zip(PARAMETERS, nominal, strict=True)),
            "settle_s": args.settle_s, "wall_s": wall_s, "workers": where, "columns": list(COLUMNS),
        },
        "types": {
            name: type_summary(found[:, COLUMNS.index(RESIDUAL)], deviations)
            for name, found in results.items()
        },
    }  # fmt: skip
    _write(args, folder, document, plants, results)
    return 0


def _run(  # noqa: PLR0917 (the study's parts, each checked by run)
    args: argparse.Namespace,
    base: list[str],
    plants: np.ndarray,
    shapers: list[str],
    batches: list[Job],
    pool: Executor | None,
) -> dict[str, np.ndarray]:
    """Every batch on ``pool`` (None: here); per shaper type, (plants, COLUMNS)."""
    results = {name: np.full((len(plants), len(COLUMNS)), np.nan) for name in shapers}
    calls = [
        ([*base], [*args.param, f"shaper.type={job.shaper}"], plants[job.start : job.stop].tolist(),
         args.settle_s)
        for job in batches
    ]  # fmt: skip
    progress, done = Progress("montecarlo", len(plants) * len(shapers)), 0
    for index, rows in completed_calls(run_plants, calls, pool):
        job = batches[index]
        results[job.shaper][job.start : job.stop] = np.asarray(rows, dtype=float)
        done += job.stop - job.start
        progress.update(done)
    progress.update(done, final=True)
    return results


def _write(
    args: argparse.Namespace,
    folder: Path,
    document: dict[str, Any],
    plants: np.ndarray,
    results: dict[str, np.ndarray],
) -> None:
    """rows.csv, the figure, montecarlo.json and summary.md; the summary (or JSON) printed."""
    write_rows_csv(folder / "rows.csv", plants, results)
    figures: list[Path] = []
    if not args.no_plots:
        from shaped_control.commands.montecarlo.figures import cdf_figure  # noqa: PLC0415 (matplotlib: with figures only)

        residual = {name: found[:, COLUMNS.index(RESIDUAL)] for name, found in results.items()}
        figures.append(cdf_figure(residual, args.share, folder / "cdf.png"))
    document = {**document, "folder": str(folder)}
    (folder / "montecarlo.json").write_text(json_text(document) + "\n")
    summary = summary_markdown(document, figures)
    (folder / "summary.md").write_text(summary)
    if args.json:
        print(json_text(document))
    else:
        print(summary.rstrip())
        print(
            f"\nwritten: {folder}/ (rows.csv, montecarlo.json, summary.md, {len(figures)} figure)"
        )
