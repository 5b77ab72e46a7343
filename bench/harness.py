"""Side-by-side measurement: ours against references, interleaved over rounds, medians.

Each comparison names a quantity (a rate, higher is better, or a cost such as seconds or
megabytes, lower is better), our code's measurement and one or more references measured
the same way on the same machine. Every round runs each of them once, in an order that
alternates from round to round, and records the load average; the result keeps every
round, the medians, and the ratio ours / reference of the medians (for a cost, reference /
ours: above 1 is always better for us). Trust the ratios: the machine is shared.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

#: What one measurement returns: the quantity, and optionally more named numbers.
Measured = float | tuple[float, Mapping[str, float]]


@dataclass(frozen=True)
class Comparison:
    """One row of the benchmark: ours against each reference."""

    name: str
    unit: str
    ours: Callable[[], Measured]
    references: Mapping[str, Callable[[], Measured]]
    higher_is_better: bool = True
    target: str = ""  # what the issue asks, in words
    target_ratio: float | None = None  # ratio to the first reference that meets it
    target_value: float | None = None  # and the least median of ours, if the target has one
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

    @property
    def met(self) -> bool | None:
        """Whether the target ratio is met against the first reference (None: no target)."""
        c = self.comparison
        if c.target_ratio is None:
            return None
        ours = self.worst("ours") if c.target_worst else self.median("ours")
        value_met = c.target_value is None or ours >= c.target_value
        limits_met = all(
            e.get("ours", {}).get(key, float("inf")) <= most
            for e in self.extras
            for key, most in c.limits.items()
        )
        return value_met and limits_met and self.ratio(next(iter(c.references))) >= c.target_ratio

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
            "median_extras": extras,
            "rounds": self.rounds,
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
    """The summary: medians, ratios and targets, one line per reference."""
    lines = [
        f"{'comparison':<44} {'ours':>12} {'reference':>12} {'ratio':>7}  target",
        "-" * 100,
    ]
    for outcome in outcomes:
        c = outcome.comparison
        for i, ref in enumerate(c.references):
            name = c.name if i == 0 else ""
            target = ""
            if i == 0 and c.target_ratio is not None:
                target = f"{c.target} ({'met' if outcome.met else 'NOT met'})"
            if c.target_worst:
                target += f" worst {outcome.worst('ours'):.4g}/{outcome.worst(ref):.4g}"
            lines.append(
                f"{name:<44} {outcome.median('ours'):>12,.4g} {outcome.median(ref):>12,.4g} "
                f"{outcome.ratio(ref):>7.2f}  vs {ref} [{c.unit}] {target}"
            )
    return "\n".join(lines)
