"""The work of `paper`: the scenario matrix planned and run, and each claim checked.

The matrix: PID and SMC each with no shaping, ZV and ZVD; SMC + ZVD at the ends of
Table II; the unshaped SMC over a range of lambda. Each run goes through the ROS 2 node
graph in lockstep and is recorded to MCAP, its signals read back from the bag
(``--offline``: the simulator, whose runs equal the graph's to about 1e-13). Runs are
compared in groups, each in one shared window (``core.metrics.compare_metrics``); the
claims (``paper.claims``) read those metrics, and the run folder gets ``report.md``
(the claims with their numbers and verdicts, then the figures), ``report.json``, the
figures and the bags.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shaped_control import __version__
from shaped_control.commands._shared.output import progress
from shaped_control.commands.paper.claims import (
    CLAIMS,
    TABLE_II_ENDS,
    Claim,
    Finding,
    Verdict,
    check,
)
from shaped_control.commands.run.compute import abandon_run, graph_signals
from shaped_control.config import Override, RunConfig, cli_override, resolve_run, scenario_path
from shaped_control.core.errors import ConfigError, ShapedControlError
from shaped_control.core.metrics import Metrics, RunSignals, compare_metrics
from shaped_control.core.parameters import NODES, WILDCARD
from shaped_control.core.simulation import simulate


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
            _progress_done(f"[{index}/{len(runs)}] {run.case.name}: simulated", done[run.case.name])
    return done


def _progress_done(head: str, outcome: Outcome) -> None:
    """Say how long a run of the matrix took, in steps, sim time and wall time."""
    steps = len(outcome.signals.t_s)
    sim_s = float(outcome.signals.t_s[-1] - outcome.signals.t_s[0])
    progress(f"{head} {steps} steps ({sim_s:.2f} s of sim time) in {outcome.wall_s:.1f} s")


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


# -- how far the window can move -----------------------------------------------------------

#: The residual window's opening is slid up to this much later (s) to find where each
#: verdict flips, in steps of FLIP_STEP_S, each flip then bisected to FLIP_RESOLUTION_S.
FLIP_SCAN_S = 2.0
FLIP_STEP_S = 0.05
FLIP_RESOLUTION_S = 0.001


@dataclass(frozen=True)
class WindowFlip:
    """How far the residual window's opening can move before a claim's verdict changes.

    ``later_s``/``earlier_s``: the smallest move (s) that changes it, opening later or
    earlier (earlier at most down to settle_s = 0: the shaper's end); None if none within
    ``scanned`` (s, later and earlier). Moves are resolved to FLIP_RESOLUTION_S.
    """

    later_s: float | None
    earlier_s: float | None
    scanned: tuple[float, float]
    flipped_to: tuple[str | None, str | None]  # the verdict past each flip

    def text(self) -> str:
        """E.g. ``flips to "holds" if the window opens 0.031 s later; none ...``."""
        parts = []
        for move, span, verdict, way in zip(
            (self.later_s, self.earlier_s), self.scanned, self.flipped_to, ("later", "earlier"),
            strict=True,
        ):  # fmt: skip
            if move is not None:
                parts.append(f'flips to "{verdict}" if the window opens {move:.3f} s {way}')
            elif span > 0.0:
                parts.append(
                    f"does not flip with the window opening up to {span:.2f} s {way} (tried "
                    f"every {1e3 * FLIP_STEP_S:g} ms)"
                )
        return "; ".join(parts)

    def to_dict(self) -> dict[str, object]:
        """JSON layout: the moves (s) and the spans scanned."""
        return {
            "later_s": self.later_s,
            "earlier_s": self.earlier_s,
            "scanned_later_s": self.scanned[0],
            "scanned_earlier_s": self.scanned[1],
            "verdict_later": self.flipped_to[0],
            "verdict_earlier": self.flipped_to[1],
        }


def _verdicts(
    signals: Mapping[str, RunSignals],
    groups: Sequence[str],
    settle_s: float,
    runs: Sequence[PlannedRun],
) -> dict[str, str] | None:
    """Each claim's verdict, the window opening ``settle_s`` after the shapers (None: empty)."""
    try:
        metrics = measure(signals, groups, settle_s)
    except ConfigError:
        return None
    return {f.claim.key: f.verdict.value for f in judge(metrics, runs)}


def _first_flip(
    at: Callable[[float], dict[str, str] | None], key: str, base: str, grid: Sequence[float]
) -> tuple[float, str] | None:
    """The smallest move on ``grid`` (then bisected) where ``key``'s verdict is not ``base``."""
    before = 0.0
    for move in grid:
        verdicts = at(move)
        if verdicts is None:
            return None
        if verdicts[key] != base:
            low, high, past = before, move, verdicts[key]
            while high - low > FLIP_RESOLUTION_S:
                middle = 0.5 * (low + high)
                mid = at(middle)
                if mid is not None and mid[key] != base:
                    high, past = middle, mid[key]
                else:
                    low = middle
            return high, past
        before = move
    return None


def window_flips(
    signals: Mapping[str, RunSignals],
    groups: Sequence[str],
    settle_s: float,
    runs: Sequence[PlannedRun],
) -> dict[str, WindowFlip]:
    """Per claim: how far the window's opening can move (later, earlier) before it flips."""
    cache: dict[float, dict[str, str] | None] = {}

    def at(move: float) -> dict[str, str] | None:
        key = round(move, 9)
        if key not in cache:
            cache[key] = _verdicts(signals, groups, settle_s + move, runs)
        return cache[key]

    base = at(0.0)
    if base is None:
        return {}
    spans = (FLIP_SCAN_S, settle_s)
    grids = [
        [sign * FLIP_STEP_S * k for k in range(1, int(span / FLIP_STEP_S + 1e-9) + 1)]
        + [sign * span]
        for sign, span in ((1.0, spans[0]), (-1.0, spans[1]))
    ]
    out = {}
    for key, verdict in base.items():
        found = [_first_flip(at, key, verdict, grid) if grid[-1] else None for grid in grids]
        out[key] = WindowFlip(
            *(None if f is None else abs(f[0]) for f in found),
            spans,
            tuple(None if f is None else f[1] for f in found),
        )
    return out


# -- the report ----------------------------------------------------------------------------


def verdict_counts(findings: Sequence[Finding]) -> dict[str, int]:
    """How many claims got each verdict."""
    return {v.value: sum(f.verdict is v for f in findings) for v in Verdict}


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
    flips: Mapping[str, WindowFlip] = field(default_factory=dict)  # claim key -> its flip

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
            "claims": [
                {
                    **finding.to_dict(),
                    **(
                        {"window_flip": self.flips[finding.claim.key].to_dict()}
                        if finding.claim.key in self.flips
                        else {}
                    ),
                }
                for finding in self.findings
            ],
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


def graph_runs(runs: Sequence[PlannedRun], folder: Path, settle_s: float) -> dict[str, Outcome]:
    """Every run over the recorded graph, into ``folder/<run>/``; a failure keeps what finished."""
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
        _progress_done("", done[name])
    return done
