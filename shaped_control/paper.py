"""`shaped-control paper`: the paper's scenario matrix run, and each of its claims checked.

The matrix: PID and SMC each with no shaping, ZV and ZVD; SMC + ZVD at the ends of
Table II; the unshaped SMC over a range of lambda. Each run goes through the ROS 2 node
graph in lockstep and is recorded to MCAP, its signals read back from the bag
(``--offline``: the simulator, whose runs equal the graph's to about 1e-13). Runs are
compared in groups, each in one shared window (``core.metrics.compare_metrics``); the
claims (``paper_claims``) read those metrics, and the run folder gets ``report.md``
(the claims with their numbers and verdicts, then the figures), ``report.json``, the
figures and the bags.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from shaped_control import __version__
from shaped_control.config import Override, RunConfig, cli_override, resolve_run, scenario_path
from shaped_control.core.errors import ConfigError, ShapedControlError, require_non_negative
from shaped_control.core.metrics import Metrics, RunSignals, compare_metrics
from shaped_control.core.parameters import NODES, WILDCARD
from shaped_control.core.simulation import simulate
from shaped_control.paper_claims import (
    CLAIMS,
    TABLE_II_ENDS,
    Claim,
    Finding,
    Verdict,
    check,
)
from shaped_control.report import json_text, summary_table


@dataclass(frozen=True)
class Case:
    """One run of the matrix: a scenario file and the values the matrix sets on top of it."""

    name: str
    scenario: str
    values: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)


#: Lambdas of the unshaped SMC's sweep besides the paper's own (smc_unshaped.yaml's 1000).
#: Above 3000 the discrete sliding mode chatters at the limit (lambda * dt > 3).
SWEEP_LAMBDAS = (10.0, 30.0, 100.0, 300.0, 3000.0)
_SWEEP = tuple(
    Case(f"smc_lambda_{lam:g}", "smc_unshaped", {"controller": {"smc_lambda": lam}})
    for lam in SWEEP_LAMBDAS
)
#: Every run of the matrix, by name.
CASES: dict[str, Case] = {
    case.name: case
    for case in (
        *(Case(name, name) for name in ("pid_unshaped", "pid_zv", "pid_zvd")),
        *(Case(name, name) for name in ("smc_unshaped", "smc_zv", "smc_zvd")),
        *(Case(name, name) for name in TABLE_II_ENDS),
        *_SWEEP,
    )
}
#: The comparison groups: runs compared in one window, and what they show.
GROUPS: dict[str, tuple[str, ...]] = {
    "pid": ("pid_unshaped", "pid_zv", "pid_zvd"),
    "smc": ("smc_unshaped", "smc_zv", "smc_zvd"),
    "shaped": ("pid_zv", "smc_zvd"),
    "table2": ("smc_unshaped", "smc_zvd", *TABLE_II_ENDS),
    "lambda": ("smc_unshaped", *(case.name for case in _SWEEP)),
}
GROUP_TITLES = {
    "pid": "PID without shaping, with ZV and with ZVD (Figs. 6-7)",
    "smc": "SMC without shaping, with ZV and with ZVD (Figs. 8, 9 and 12)",
    "shaped": "the paper's two results: PID + ZV and SMC + ZVD (Figs. 7-8)",
    "table2": "SMC + ZVD at the ends of Table II, and the unshaped SMC (Figs. 10-11)",
    "lambda": "the unshaped SMC over a range of lambda (Sec. V)",
}


GRAPH_ENGINE = "ROS 2 node graph (lockstep, recorded to MCAP)"


@dataclass(frozen=True)
class PlannedRun:
    """A case resolved: its params file, the values on top (the user's, then the matrix's)."""

    case: Case
    path: Path
    values: dict[str, dict[str, Any]]
    config: RunConfig

    @property
    def smc_lambda(self) -> float:
        """The run's SMC lambda (1/s), as resolved."""
        return float(self.config.values["controller"]["smc_lambda"])


def _merged(overrides: Sequence[Override], case: Case) -> dict[str, dict[str, Any]]:
    values: dict[str, dict[str, Any]] = {}
    for override in overrides:
        values.setdefault(override.section, {})[override.name] = override.value
    for section, named in case.values.items():
        values.setdefault(section, {}).update(named)
    return values


def _varied(runs: Sequence[PlannedRun]) -> set[tuple[str, str]]:
    """(node, parameter) whose values differ between the runs."""
    return {
        (node, name)
        for node in NODES
        for name, value in runs[0].config.values[node].items()
        if any(run.config.values[node][name] != value for run in runs[1:])
    }


def plan(groups: Sequence[str], texts: Sequence[str] = ()) -> list[PlannedRun]:
    """The runs of ``groups``, each resolved with ``-p`` texts ``texts`` on top, all checked.

    A ``-p`` may not set what the matrix varies between runs (that would run another
    matrix) nor the mode (the matrix runs in lockstep).
    """
    overrides = [cli_override(text) for text in texts]
    bare = {}
    for name, case in CASES.items():
        path = scenario_path(case.scenario)
        bare[name] = PlannedRun(case, path, {}, resolve_run([path], values=case.values))
    varied = _varied(list(bare.values()))  # over the whole matrix, whatever runs now
    for override, text in zip(overrides, texts, strict=True):
        if override.name == "mode":
            raise ConfigError(f"-p {text}: the paper's matrix runs in lockstep")
        nodes = NODES if override.section == WILDCARD else (override.section,)
        if any((node, override.name) in varied for node in nodes):
            raise ConfigError(
                f"-p {text}: {override.name} is what the matrix varies between its runs"
            )
    planned = []
    for name in dict.fromkeys(name for group in groups for name in GROUPS[group]):
        run = bare[name]
        values = _merged(overrides, run.case)
        try:
            config = resolve_run([run.path], values=values)
            planned.append(PlannedRun(run.case, run.path, values, config))
        except ConfigError as error:
            raise ConfigError(f"run {run.case.name}: {error}") from None
    return planned


@dataclass(frozen=True)
class Outcome:
    """One run done: its signals and its wall time (s)."""

    signals: RunSignals
    wall_s: float


def simulate_all(runs: Sequence[PlannedRun], progress: bool = True) -> dict[str, Outcome]:
    """Every run through the offline simulator."""
    done = {}
    for index, run in enumerate(runs, start=1):
        started = time.monotonic()
        signals = simulate(run.config.scenario).signals()
        done[run.case.name] = Outcome(signals, time.monotonic() - started)
        if progress:
            _say(f"[{index}/{len(runs)}] {run.case.name}: simulated", done[run.case.name])
    return done


def _say(head: str, outcome: Outcome) -> None:
    steps = len(outcome.signals.t_s)
    sim_s = float(outcome.signals.t_s[-1] - outcome.signals.t_s[0])
    print(f"{head} {steps} steps ({sim_s:.2f} s of sim time) in {outcome.wall_s:.1f} s",
          file=sys.stderr, flush=True)  # fmt: skip


def measure(
    signals: Mapping[str, RunSignals], groups: Sequence[str], settle_s: float
) -> dict[str, dict[str, Metrics]]:
    """Each group's runs compared in the window they share."""
    measured = {}
    for group in groups:
        try:
            measured[group] = compare_metrics({n: signals[n] for n in GROUPS[group]}, settle_s)
        except ShapedControlError as error:
            raise ConfigError(f"group {group}: {error}") from None
    return measured


def claims_for(groups: Sequence[str]) -> tuple[list[Claim], list[str]]:
    """(the claims whose groups were all run, the keys of those left out)."""
    kept = [c for c in CLAIMS if set(c.groups) <= set(groups)]
    return kept, [c.key for c in CLAIMS if c not in kept]


def judge(
    metrics: Mapping[str, Mapping[str, Metrics]], runs: Sequence[PlannedRun]
) -> list[Finding]:
    """Every claim whose groups are in ``metrics``, checked on them."""
    lambdas = {run.case.name: run.smc_lambda for run in runs}
    return [check(claim, metrics, lambdas) for claim in claims_for(list(metrics))[0]]


def _leaves(data: Any, prefix: str = "") -> Iterator[tuple[str, float]]:
    """Every number in a nested dict/list, with its path."""
    if isinstance(data, Mapping):
        for key, value in data.items():
            yield from _leaves(value, f"{prefix}/{key}")
    elif isinstance(data, list | tuple):
        for i, value in enumerate(data):
            yield from _leaves(value, f"{prefix}[{i}]")
    elif isinstance(data, int | float) and not isinstance(data, bool):
        yield prefix, float(data)


def largest_difference(
    a: Mapping[str, Mapping[str, Metrics]], b: Mapping[str, Mapping[str, Metrics]]
) -> float:
    """The largest |difference| between any two corresponding metrics (SI units)."""
    left = dict(_leaves({g: {n: m.to_dict() for n, m in r.items()} for g, r in a.items()}))
    right = dict(_leaves({g: {n: m.to_dict() for n, m in r.items()} for g, r in b.items()}))
    if left.keys() != right.keys():
        raise ShapedControlError("the graph's and the simulator's metrics differ in layout")
    return max(abs(left[k] - right[k]) for k in left)


# -- the report ----------------------------------------------------------------------------


def verdict_counts(findings: Sequence[Finding]) -> dict[str, int]:
    """How many claims got each verdict."""
    return {v.value: sum(f.verdict is v for f in findings) for v in Verdict}


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _number(value: float) -> str:
    return f"{value:.4g}" if abs(value) < 1e4 else f"{value:,.0f}"


def claims_markdown(findings: Sequence[Finding]) -> str:
    """The claims table of report.md: words, place, reading, numbers, verdict."""
    lines = [
        "| # | where | the paper says | read as | numbers | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for i, finding in enumerate(findings, start=1):
        claim = finding.claim
        numbers = "<br>".join(
            f"{_cell(label)} = {_number(value)}" for label, value in finding.reading.numbers.items()
        )
        lines.append(
            f"| {i} | {claim.source} | “{_cell(claim.quote)}” | {_cell(claim.criterion)} "
            f"| {numbers} | **{finding.verdict.value}** |"
        )
    return "\n".join(lines)


def claims_table(findings: Sequence[Finding]) -> str:
    """The plain-text summary printed at the end: one line per claim."""
    rows = [(str(i), f.claim.key, f.claim.source, f.verdict.value)
            for i, f in enumerate(findings, start=1)]  # fmt: skip
    head = ("#", "claim", "where", "verdict")
    widths = [max(len(r[c]) for r in [head, *rows]) for c in range(4)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines.append("-" * len(lines[0]))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join([*lines, "", f"{tally(findings)}"])


def tally(findings: Sequence[Finding]) -> str:
    """``15 claims: 7 holds, ...``."""
    counts = ", ".join(f"{n} {v}" for v, n in verdict_counts(findings).items())
    return f"{len(findings)} claim{'' if len(findings) == 1 else 's'}: {counts}"


@dataclass(frozen=True)
class PaperRun:
    """Everything the report says: how the matrix ran and what its runs gave."""

    engine: str
    settle_s: float
    overrides: tuple[str, ...]
    runs: tuple[PlannedRun, ...]
    outcomes: Mapping[str, Outcome]
    metrics: Mapping[str, Mapping[str, Metrics]]
    findings: tuple[Finding, ...]
    left_out: tuple[str, ...]
    graph_vs_offline: float | None  # largest |difference| of any metric; None: offline

    def to_dict(self) -> dict[str, Any]:
        """report.json."""
        return {
            "version": __version__,
            "engine": self.engine,
            "settle_s": self.settle_s,
            "overrides": list(self.overrides),
            "units": "SI (m, N, s) in groups; claims' numbers carry their unit in the label",
            "graph_vs_offline_max_abs_diff": self.graph_vs_offline,
            "verdicts": verdict_counts(self.findings),
            "claims": [finding.to_dict() for finding in self.findings],
            "claims_left_out": list(self.left_out),
            "groups": {
                group: {name: m.to_dict() for name, m in runs.items()}
                for group, runs in self.metrics.items()
            },
            "runs": {
                run.case.name: {
                    "scenario": str(run.path),
                    "values": run.values,
                    "steps": len(self.outcomes[run.case.name].signals.t_s),
                    "wall_s": self.outcomes[run.case.name].wall_s,
                }
                for run in self.runs
            },
        }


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
        claims_markdown(result.findings),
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
    lines += ["## Runs", "", "| run | scenario | values on top | steps | wall [s] |",
              "|---|---|---|---|---|"]  # fmt: skip
    for run in result.runs:
        outcome = result.outcomes[run.case.name]
        values = ", ".join(
            f"{section}.{name}={value}" for section, named in run.values.items()
            for name, value in named.items()
        ) or "-"  # fmt: skip
        lines.append(
            f"| {run.case.name} | {run.path.name} | {_cell(values)} | {len(outcome.signals.t_s)} "
            f"| {outcome.wall_s:.1f} |"
        )
    return "\n".join(lines) + "\n"


# -- the command ---------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `shaped-control paper` (``--settle-s`` is added by the CLI)."""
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
    parser.add_argument(
        "-p", "--param", action="append", default=[], metavar="NODE.NAME=VALUE",
        help="set a parameter on every run, e.g. -p plant.duration_s=6 (not one the matrix "
        "varies, nor the mode)",
    )  # fmt: skip
    parser.add_argument("--out", default="runs", help="parent of the run folder (default: runs)")
    parser.add_argument("--json", action="store_true", help="print report.json to stdout")


def _graph_runs(runs: Sequence[PlannedRun], folder: Path, settle_s: float) -> dict[str, Outcome]:
    """Every run over the recorded graph, into ``folder/<run>/``; a failure keeps what finished."""
    from shaped_control.main_job import abandon_run, graph_signals

    done: dict[str, Outcome] = {}
    for index, run in enumerate(runs, start=1):
        name = run.case.name
        started = time.monotonic()
        try:
            (folder / name).mkdir()
            print(f"[{index}/{len(runs)}] {name}: running ...", end="", file=sys.stderr, flush=True)
            signals = graph_signals(run.path, folder / name, values=run.values)
        except BaseException as error:
            print(file=sys.stderr)  # end the progress line
            abandon_run(folder, name, {n: o.signals for n, o in done.items()}, settle_s, error)
            raise
        done[name] = Outcome(signals, time.monotonic() - started)
        _say("", done[name])
    return done


def run_paper(args: argparse.Namespace) -> int:
    """Handler of `shaped-control paper`."""
    from shaped_control.main_job import check_graph_files, check_out, new_run_folder
    from shaped_control.paper_figures import write_figures

    require_non_negative("settle_s", args.settle_s, "the residual window")
    groups = list(dict.fromkeys(args.group or GROUPS))
    runs = plan(groups, args.param)
    if not args.offline:
        check_graph_files([run.path for run in runs])
    check_out(Path(args.out))
    if not args.offline:
        print(f"checking the matrix offline first ({len(runs)} runs):", file=sys.stderr)
    offline = simulate_all(runs)
    offline_metrics = measure({n: o.signals for n, o in offline.items()}, groups, args.settle_s)
    folder = new_run_folder(Path(args.out), "paper-claims" + ("-offline" if args.offline else ""))
    engine = "offline simulator" if args.offline else GRAPH_ENGINE
    print(f"run folder: {folder}\nengine: {engine}", file=sys.stderr)
    outcomes = offline if args.offline else _graph_runs(runs, folder, args.settle_s)
    metrics = (
        offline_metrics
        if args.offline
        else measure({n: o.signals for n, o in outcomes.items()}, groups, args.settle_s)
    )
    findings = judge(metrics, runs)
    result = PaperRun(
        engine=engine,
        settle_s=args.settle_s,
        overrides=tuple(args.param),
        runs=tuple(runs),
        outcomes=outcomes,
        metrics=metrics,
        findings=tuple(findings),
        left_out=tuple(claims_for(groups)[1]),
        graph_vs_offline=None if args.offline else largest_difference(metrics, offline_metrics),
    )
    signals = {name: outcome.signals for name, outcome in outcomes.items()}
    figures = write_figures(folder, signals, metrics, {r.case.name: r.smc_lambda for r in runs})
    (folder / "report.md").write_text(report_markdown(result, figures))
    as_json = result.to_dict()
    (folder / "report.json").write_text(json_text(as_json) + "\n")
    if args.json:
        print(json_text(as_json))
        return 0
    print(claims_table(findings))
    if result.graph_vs_offline is not None:
        print(f"graph vs offline simulator: largest difference {result.graph_vs_offline:.1e}")
    print(f"\nwritten: {folder}/ (report.md, report.json, {len(figures)} figures"
          + ("" if args.offline else ", one bag per run") + ")")  # fmt: skip
    return 0
