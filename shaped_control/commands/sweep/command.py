"""`shaped-control sweep`: a grid or random sample over the parameter table, or a ready study.

The rows are checked first (each exactly as ``simulate -p`` checks its values), grouped into
batches that ``simulate_batch`` can run together, and run in ``-j`` worker processes with
progress on stderr. A run folder ``<out>/<UTC>-sweep-<name>/`` gets ``rows.csv``,
``rows.json``, ``summary.md`` (the worst case of every metric, with where it occurs) and
the figures; stdout gets a summary table, or with ``--json`` the document of rows.json.
"""

from __future__ import annotations

import argparse
import csv
import shutil
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from shaped_control.commands._shared.output import json_text
from shaped_control.commands._shared.run_folder import check_out, new_run_folder
from shaped_control.commands.sweep.compute import (
    MAX_BATCH_ROWS,
    Progress,
    batch_size,
    default_jobs,
    plan,
    run_batches,
    worker_pool,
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
from shaped_control.core.metrics import DEFAULT_SETTLE_S
from shaped_control.core.sweep import MAX_ROWS, metric_columns, worst_cases

WINDOW_NOTE = (
    "Each row's metrics are those of its own run, in its own residual window (from the end "
    "of its shaper + settle_s to the end of the wait), as `shaped-control simulate` reports "
    "them; its unshaped twin (the same parameters, shaper.type=none) is measured in that "
    "same window, and reduction = 1 - residual_vibration / unshaped_residual_vibration. "
    "shaper_v is the shaper's theoretical residual vibration (open loop) at the plant's "
    "actual hidden mode (hidden_wn_rad_s, hidden_zeta)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `shaped-control sweep`."""
    parser.add_argument(
        "-p", "--param", action="append", default=[], metavar="NODE.NAME=SPEC",
        help="an axis: start:stop:count (evenly spaced, ends included), a,b,c (these values) "
        "or one value; several -p make a grid of every combination (repeatable)",
    )  # fmt: skip
    parser.add_argument(
        "--params-file", metavar="SCENARIO",
        help="base scenario (name or params file) under the axes; for --study mismatch, the "
        "base instead of pid_zv",
    )  # fmt: skip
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
    parser.add_argument(
        "-j", "--jobs", type=int, default=None, metavar="N",
        help="worker processes (default: the CPUs this process may use)",
    )  # fmt: skip
    parser.add_argument(
        "--batch-rows", type=int, default=None, metavar="N",
        help=f"rows simulated together in one batch (default: {MAX_BATCH_ROWS}, fewer only to "
        "give every job a batch)",
    )  # fmt: skip
    parser.add_argument("--name", help="name of the run folder (default: the study, or 'grid')")
    parser.add_argument("--out", default="runs", help="parent of the run folder (default: runs)")
    parser.add_argument("--no-plots", action="store_true", help="write no figures")
    parser.add_argument("--json", action="store_true", help="print the rows.json document")
    parser.add_argument(
        "--settle-s", type=float, default=DEFAULT_SETTLE_S, metavar="S",
        help=f"open each residual window S s after the shaper ends (default {DEFAULT_SETTLE_S})",
    )  # fmt: skip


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
    """The number of jobs (default: the usable CPUs); ConfigError for a bad number."""
    jobs = default_jobs() if args.jobs is None else args.jobs
    require_range("--jobs", jobs, 1, 256)
    if args.batch_rows is not None:
        require_range("--batch-rows", args.batch_rows, 1, 10_000)
    if args.random is not None:
        require_range("--random", args.random, 1, MAX_ROWS)
    elif args.seed is not None:
        raise ConfigError("--seed seeds a --random sample: give --random N too")
    if args.name is not None and (not args.name or "/" in args.name or args.name in (".", "..")):
        raise ConfigError(f"--name {args.name!r}: expected one folder name (no '/')")
    require_range("--settle-s", args.settle_s, 0.0, 3600.0)
    return int(jobs)


def _document(
    args: argparse.Namespace, arms: Sequence[Arm], records: Mapping[str, list[dict[str, Any]]]
) -> dict[str, Any]:
    """rows.json: the sweep's definition, its rows, and each arm's worst cases."""
    out: dict[str, Any] = {
        "study": args.study,
        "settle_s": args.settle_s,
        "window": WINDOW_NOTE,
        "units": "SI: m, s, N, rad/s; fractions for saturated_fraction, reduction, shaper_v",
        "arms": {},
    }
    for arm in arms:
        rows = records[arm.name]
        columns = metric_columns(rows, arm.keys)
        worst = {
            column: {
                "value": value,
                "row": index,
                "parameters": {k: rows[index][k] for k in arm.keys},
            }
            for column, (value, index) in worst_cases(rows, columns).items()
        }
        out["arms"][arm.name] = {
            "base_files": list(arm.base_files),
            "axes": arm.keys,
            "random": args.random,
            "seed": (args.seed or 0) if args.random is not None else None,
            "worst": worst,
            "rows": rows,
        }
    return out


def _write_csv(
    path: Path, arms: Sequence[Arm], records: Mapping[str, list[dict[str, Any]]]
) -> None:
    """Every arm's rows in one table, ``arm`` and ``row`` first (lists as ``[a; b]``)."""
    columns: list[str] = ["arm", "row"]
    for arm in arms:
        for record in records[arm.name][:1]:
            columns += [c for c in record if c not in columns]
    with path.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, columns, restval="")
        writer.writeheader()
        for arm in arms:
            for index, record in enumerate(records[arm.name]):
                cells = {k: _cell(v) for k, v in record.items()}
                writer.writerow({"arm": arm.name, "row": index, **cells})


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, list):
        return "[" + "; ".join(map(str, value)) + "]"
    return repr(value) if isinstance(value, float) else value


def worst_table(worst: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """A Markdown table: each metric's worst value and the parameters where it occurs."""
    lines = ["| metric | worst | unit | row | where |", "|---|---|---|---|---|"]
    for column, found in worst.items():
        where = ", ".join(f"{k}={_short(v)}" for k, v in found["parameters"].items())
        lines.append(
            f"| {column} | {_short(found['value'])} | {unit(column)} | {found['row']} | {where} |"
        )
    return lines


def unit(column: str) -> str:
    """The SI unit of a metric column, from its name ('' for a fraction)."""
    name = column.rpartition(".")[2]
    if name.endswith("_ms"):
        return "ms"
    if name.endswith("_s") or "delay" in name:
        return "s"
    if "error" in name or "vibration" in name or "deviation" in name:
        return "m"
    if "peak" in name or name.endswith("_n"):
        return "N"
    return ""


def _short(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _summary(
    args: argparse.Namespace, document: Mapping[str, Any], wall_s: float, figures: Sequence[Path]
) -> str:
    """summary.md: what ran, each arm's worst cases, the figures."""
    title = f"study {args.study}" if args.study else "sweep"
    lines = [f"# shaped-control sweep: {title}", ""]
    total = sum(len(a["rows"]) for a in document["arms"].values())
    lines.append(f"{total} rows (each with its unshaped twin) in {wall_s:.1f} s; settle_s = "
                 f"{args.settle_s:g} s.")  # fmt: skip
    lines += ["", document["window"], ""]
    for name, arm in document["arms"].items():
        base = ", ".join(arm["base_files"]) or "the table's defaults"
        lines += [f"## {name}", "", f"Base: {base}; axes: {', '.join(arm['axes'])}; "
                  f"{len(arm['rows'])} rows. Worst case of every metric (largest; smallest for "
                  "reduction):", ""]  # fmt: skip
        lines += [*worst_table(arm["worst"]), ""]
    if figures:
        lines += ["## Figures", ""] + [f"- `{p.name}`" for p in figures]
    return "\n".join(lines).rstrip() + "\n"


def run(args: argparse.Namespace) -> int:
    """Handler of `shaped-control sweep`."""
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
    label = args.name or args.study or "grid"
    folder = new_run_folder(Path(args.out), f"sweep-{label}")
    print(
        f"run folder: {folder}\n{total} rows in {len(batches)} batches on {jobs} job(s)",
        file=sys.stderr,
    )
    try:
        if jobs == 1 or len(batches) == 1:
            records = run_batches(batches, args.settle_s, None, Progress("sweep", total))
        else:
            with worker_pool(min(jobs, len(batches))) as pool:
                records = run_batches(batches, args.settle_s, pool, Progress("sweep", total))
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        print(f"removed {folder}: the sweep did not finish", file=sys.stderr)
        raise
    wall_s = time.monotonic() - started
    document = _document(args, arms, records)
    _write_csv(folder / "rows.csv", arms, records)
    (folder / "rows.json").write_text(json_text({**document, "folder": str(folder)}) + "\n")
    figures: list[Path] = []
    if not args.no_plots:
        from shaped_control.commands.sweep.figures import sweep_figures  # noqa: PLC0415 (matplotlib: with figures only)

        figures = sweep_figures(
            arms, records, folder, random=args.random is not None, study=args.study
        )
    summary = _summary(args, document, wall_s, figures)
    if args.study == "mismatch":
        from shaped_control.commands.sweep.figures import mismatch_summary  # noqa: PLC0415 (matplotlib: with figures only)

        summary += "\n" + mismatch_summary(records)
    (folder / "summary.md").write_text(summary)
    if args.json:
        print(json_text({**document, "folder": str(folder)}))
    else:
        print(summary.rstrip())
        print(f"\nwritten: {folder}/ (rows.csv, rows.json, summary.md, {len(figures)} figures)")
    return 0
