"""Side-by-side measurement: ours against references, interleaved over rounds, medians.

Each comparison names a quantity (a rate, higher is better, or a cost such as seconds or
megabytes, lower is better), our code's measurement and one or more references measured
the same way on the same machine. Every round runs each of them once, in an order that
alternates from round to round, and records the load average; the result keeps every
round, the medians, and the ratio ours / reference of the medians (for a cost, reference /
ours: above 1 is always better for us). Trust the ratios: the machine is shared.
"""

from __future__ import annotations

import math
import os
import statistics
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

#: What one measurement returns: the quantity, and optionally more named numbers.
Measured = float | tuple[float, Mapping[str, float]]


@dataclass(frozen=True)
class Check:
    """One part of a target: what is asked, the bound, what was measured."""

    what: str
    want: float
    got: float
    at_least: bool  # the bound is a least value (a rate), else a most (a cost, a limit)

    @property
    def met(self) -> bool:
        """Whether the measured value is within the bound."""
        return self.got >= self.want if self.at_least else self.got <= self.want

    def __str__(self) -> str:
        bound = ">=" if self.at_least else "<="
        return f"{self.what} {self.got:,.4g} ({bound} {self.want:,.4g}: {_yes(self.met)})"

    def to_dict(self) -> dict[str, object]:
        """The check as the JSON holds it."""
        return {"what": self.what, "want": self.want, "got": self.got,
                "at_least": self.at_least, "met": self.met}  # fmt: skip


def _yes(met: bool | None) -> str:
    """``yes``, ``no``, or empty for no target."""
    return "" if met is None else "yes" if met else "no"


@dataclass(frozen=True)
class Comparison:
    """One row of the benchmark: ours against each reference."""

    name: str
    unit: str
    ours: Callable[[], Measured]
    references: Mapping[str, Callable[[], Measured]]
    higher_is_better: bool = True
    target: str = ""  # what the issue asks, in words
    target_ratio: float | None = None  # least ratio to the first reference (0: none)
    target_value: float | None = None  # least median of ours for a rate, most for a cost
    target_worst: bool = False  # target_value holds for ours's worst round, not its median
    limits: Mapping[str, float] = field(default_factory=dict)  # most of an extra of ours, any round
    notes: str = ""


@dataclass
class Outcome:
    """The rounds of one comparison and what they come to."""

    comparison: Comparison
    rounds: list[dict[str, float]] = field(default_factory=list)
    extras: list[dict[str, dict[str, float]]] = field(default_factory=list)
    loads: list[float] = field(default_factory=list)

    def median(self, who: str) -> float:
        """Median over the rounds of ``who`` (``ours`` or a reference's name)."""
        return statistics.median(r[who] for r in self.rounds)

    def worst(self, who: str) -> float:
        """The worst round of ``who``: the lowest of a rate, the highest of a cost."""
        values = [r[who] for r in self.rounds]
        return min(values) if self.comparison.higher_is_better else max(values)

    def ratio(self, reference: str) -> float:
        """Ours against ``reference``, medians; above 1: ours is better."""
        ours, ref = self.median("ours"), self.median(reference)
        if self.comparison.higher_is_better:
            return ours / ref if ref else float("inf")
        return ref / ours if ours else float("inf")

    def checks(self) -> dict[str, Check]:
        """Each part of the target, measured: the ratio, the value, each limit on an extra.

        ``ratio``: against the first reference, at least ``target_ratio`` (none for 0);
        ``value``: ours's median (its worst round with ``target_worst``) at least
        ``target_value`` for a rate, at most for a cost; each key of ``limits``: the most
        of that extra of ours over the rounds (a round without it counts as infinite).
        """
        c = self.comparison
        found: dict[str, Check] = {}
        if c.target_ratio:
            first = next(iter(c.references))
            found["ratio"] = Check(f"ratio vs {first}", c.target_ratio, self.ratio(first), True)
        if c.target_value is not None:
            which = "worst round" if c.target_worst else "median"
            got = self.worst("ours") if c.target_worst else self.median("ours")
            found["value"] = Check(f"{which} of ours [{c.unit}]", c.target_value, got,
                                   c.higher_is_better)  # fmt: skip
        for key, most in c.limits.items():
            got = max(e.get("ours", {}).get(key, math.inf) for e in self.extras or [{}])
            found[key] = Check(f"{key} of ours, every round", most, got, False)
        return found

    @property
    def met(self) -> bool | None:
        """Whether every part of the target holds (None: the comparison has no target)."""
        c = self.comparison
        if c.target_ratio is None and c.target_value is None and not c.limits:
            return None
        return all(check.met for check in self.checks().values())

    def to_dict(self) -> dict[str, object]:
        """Everything measured, for the JSON output."""
        c = self.comparison
        extras: dict[str, dict[str, float]] = {}
        for who in ["ours", *c.references]:
            keys = {k for e in self.extras for k in e.get(who, {})}
            extras[who] = {
                k: statistics.median(e[who][k] for e in self.extras if k in e.get(who, {}))
                for k in sorted(keys)
            }
        return {
            "name": c.name,
            "unit": c.unit,
            "higher_is_better": c.higher_is_better,
            "target": c.target,
            "target_ratio": c.target_ratio,
            "target_value": c.target_value,
            "met": self.met,
            "notes": c.notes,
            "target_worst": c.target_worst,
            "limits": dict(c.limits),
            "median": {who: self.median(who) for who in ["ours", *c.references]},
            "worst": {who: self.worst(who) for who in ["ours", *c.references]},
            "ratio": {ref: self.ratio(ref) for ref in c.references},
            "checks": {key: check.to_dict() for key, check in self.checks().items()},
            "median_extras": extras,
            "rounds": self.rounds,
            "round_extras": self.extras,
            "load_1min": self.loads,
        }


def progress(text: str) -> None:
    """One line of progress on stderr."""
    print(text, file=sys.stderr, flush=True)


def run(comparison: Comparison, rounds: int) -> Outcome:
    """Measure ``comparison`` over ``rounds`` rounds, ours and references interleaved."""
    outcome = Outcome(comparison)
    contenders: list[tuple[str, Callable[[], Measured]]] = [("ours", comparison.ours)]
    contenders += list(comparison.references.items())
    for index in range(rounds):
        order = contenders if index % 2 == 0 else contenders[::-1]
        values: dict[str, float] = {}
        extras: dict[str, dict[str, float]] = {}
        outcome.loads.append(os.getloadavg()[0])
        for who, measure in order:
            started = time.monotonic()
            measured = measure()
            value, extra = measured if isinstance(measured, tuple) else (measured, {})
            values[who], extras[who] = float(value), dict(extra)
            progress(
                f"  {comparison.name} round {index + 1}/{rounds}: {who} {value:,.4g} "
                f"{comparison.unit} ({time.monotonic() - started:.1f} s)"
            )
        outcome.rounds.append(values)
        outcome.extras.append(extras)
    return outcome


def table(outcomes: list[Outcome]) -> str:
    """The summary: medians and ratios, one line per reference; then each target's checks."""
    width = max([44, *(len(o.comparison.name) for o in outcomes)])
    lines = [
        f"{'comparison':<{width}} {'ours':>12} {'reference':>12} {'ratio':>7} {'met':>4}  vs",
        "-" * (width + 56),
    ]
    for outcome in outcomes:
        c = outcome.comparison
        for i, ref in enumerate(c.references):
            first = i == 0
            lines.append(
                f"{c.name if first else '':<{width}} {outcome.median('ours'):>12,.4g} "
                f"{outcome.median(ref):>12,.4g} {outcome.ratio(ref):>7.2f} "
                f"{_yes(outcome.met) if first else '':>4}  {ref} [{c.unit}]"
            )
    lines += ["", "targets (met: every check holds):"]
    for outcome in outcomes:
        if outcome.met is not None:
            c = outcome.comparison
            lines.append(f"  {c.name}: {c.target}: {'met' if outcome.met else 'NOT met'}")
            lines += [f"    {check}" for check in outcome.checks().values()]
    return "\n".join(lines)
