"""The paper's claims, each with its words, its place and a predicate over the runs' metrics.

A claim reads the metrics of its comparison groups (runs compared in one shared window,
``core.metrics.compare_metrics``) and gives the numbers it used and two booleans: whether
it holds measured against the unshaped reference (the paper's own measure: "the
deviation from the desired trajectory given in Fig. 5") and whether it holds against the
shaped reference (the feedback's own tracking, apart from the shaper's delay). The
verdict comes from those two booleans alone, in ``verdict_of``: no claim states its own.

How the paper's words are read as numbers is each claim's ``criterion``, stated in the
report beside the numbers.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import Enum
from itertools import pairwise

from shaped_control.core.errors import ShapedControlError
from shaped_control.core.metrics import MassMetrics, Metrics

#: The actuator limit of Table I and of eq. 7 (N): what the effort claims quote.
PAPER_UMAX_N = 75.0
#: The shaper durations the paper gives (s): eq. 8 (ZV, t2) and eq. 16 (ZVD, t3).
PAPER_ZV_S = 0.3146
PAPER_ZVD_S = 0.6291
#: The SMC's lambda of Sec. V-A (1/s).
PAPER_LAMBDA = 1000.0
#: A delay measured in a run is on the control grid: it may differ by one period (s).
DELAY_TOLERANCE_S = 0.001
#: "Eliminated": at least this share of the residual deflection of m2 is gone.
ELIMINATED = 0.90
#: "Significant" and "far superior": a factor of at least this between two errors.
FACTOR = 2.0
#: "Robust": no end of Table II makes an error more than this times the nominal one.
ROBUST_FACTOR = 1.5
#: "Will not improve": no larger lambda lowers m2's error by this share or more.
NO_IMPROVEMENT = 0.10

Groups = Mapping[str, Mapping[str, Metrics]]  # group -> run -> its metrics in the group


class Verdict(str, Enum):
    """What the runs say of a claim."""

    HOLDS = "holds"
    SHAPED_ONLY = "holds only against the shaped reference"
    FAILS = "does not hold"


@dataclass(frozen=True)
class Margin:
    """A claim's tightest comparison: a number against the line the criterion draws."""

    what: str  # the number, e.g. "pid_zv reduction"
    value: float
    line: float
    unit: str  # "%" (the margin in points), "x", "N", "ms"
    above: bool  # the claim needs value >= line (else value <= line)

    @property
    def signed(self) -> float:
        """How far the value is on the holding side of the line (negative: it fails)."""
        return self.value - self.line if self.above else self.line - self.value

    def text(self) -> str:
        """E.g. ``pid_zv reduction 89.1 % against the 90 % line: -0.9 points``."""
        gap = "points" if self.unit == "%" else self.unit
        return (
            f"{self.what} {self.value:.4g} {self.unit} against the {self.line:.4g} {self.unit} "
            f"line: {self.signed:+.3g} {gap}"
        )

    def to_dict(self) -> dict[str, object]:
        """JSON layout of a margin."""
        return {"what": self.what, "value": self.value, "line": self.line, "unit": self.unit,
                "needs": ">=" if self.above else "<=", "margin": self.signed}  # fmt: skip


def tightest(*margins: Margin) -> Margin:
    """The margin closest to failing (relative to its line), or the worst failure."""
    return min(margins, key=lambda m: m.signed / max(abs(m.line), 1e-12))


@dataclass(frozen=True)
class Reading:
    """A claim's predicate evaluated: the numbers it used and what they say.

    ``margins``: the tightest comparison against each reference (``raw``, ``shaped``), so
    that a verdict can say how near its line it is.
    """

    numbers: dict[str, float]  # label (with its unit) -> value
    raw: bool  # holds measured against the unshaped reference (the paper's measure)
    shaped: bool  # holds measured against the shaped reference
    margins: dict[str, Margin] = field(default_factory=dict)  # "raw", "shaped" -> tightest

    @classmethod
    def from_margins(cls, numbers: dict[str, float], margins: dict[str, Margin]) -> Reading:
        """The reading whose verdict per reference is its margin's: holds at or over 0."""
        held = (margins[ref].signed >= 0 for ref, _ in _REFERENCES)
        return cls(numbers, *held, margins)


def verdict_of(reading: Reading) -> Verdict:
    """The verdict: the paper's own measure first, then the shaped reference."""
    if reading.raw:
        return Verdict.HOLDS
    return Verdict.SHAPED_ONLY if reading.shaped else Verdict.FAILS


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and how the runs check it."""

    key: str
    source: str  # section, figure or equation
    quote: str  # the paper's words
    criterion: str  # how the words are read as numbers
    groups: tuple[str, ...]  # the comparison groups it reads
    predicate: Callable[[Groups, Mapping[str, float]], Reading]  # (metrics, lambdas)


@dataclass(frozen=True)
class Finding:
    """A claim checked: its reading and the verdict computed from it."""

    claim: Claim
    reading: Reading

    @property
    def verdict(self) -> Verdict:
        """The verdict of ``verdict_of``."""
        return verdict_of(self.reading)

    def to_dict(self) -> dict[str, object]:
        """The claim, its numbers and verdict, for report.json."""
        claim = self.claim
        return {
            "key": claim.key,
            "source": claim.source,
            "quote": claim.quote,
            "criterion": claim.criterion,
            "groups": list(claim.groups),
            "numbers": dict(self.reading.numbers),
            "holds_vs_raw_reference": self.reading.raw,
            "holds_vs_shaped_reference": self.reading.shaped,
            "margins": {ref: m.to_dict() for ref, m in self.reading.margins.items()},
            "verdict": self.verdict.value,
        }


def check(claim: Claim, groups: Groups, lambdas: Mapping[str, float]) -> Finding:
    """Evaluate ``claim`` on the groups' metrics (``lambdas``: SMC lambda of each run)."""
    return Finding(claim, claim.predicate(groups, lambdas))


# -- what the predicates read --------------------------------------------------------------


def _rms(mass: MassMetrics, shaped: bool) -> float:
    return mass.rms_error_shaped if shaped else mass.rms_error


def _mm(value: float) -> float:
    return 1e3 * value


def _errors(runs: Mapping[str, Metrics], names: tuple[str, ...]) -> dict[str, float]:
    """RMS errors of m1 and m2 of ``names``, against both references (mm)."""
    numbers = {}
    for name in names:
        for mass in ("m1", "m2"):
            metrics = getattr(runs[name], mass)
            numbers[f"{name} {mass} rms error vs raw [mm]"] = _mm(metrics.rms_error)
            numbers[f"{name} {mass} rms error vs shaped [mm]"] = _mm(metrics.rms_error_shaped)
    return numbers


def _reduction(before: float, after: float) -> float:
    """The share of ``before`` that ``after`` removed (1: all of it)."""
    return 1.0 - after / before if before > 0.0 else 0.0


def _peak_command(metrics: Metrics, run: str) -> float:
    peak = metrics.effort.peak_command
    if peak is None:
        raise ShapedControlError(f"run {run} lacks the controller's command: no effort claim")
    return peak


#: The two references, by the name the margins use, and whether each is the shaped one.
_REFERENCES = (("raw", False), ("shaped", True))


def _agreeing(numbers: dict[str, float], margin: Margin, ok: bool | None = None) -> Reading:
    """A reading whose numbers need no reference (both agree); ``ok`` defaults to the margin's."""
    holds = margin.signed >= 0 if ok is None else ok
    return Reading(numbers, holds, holds, {"raw": margin, "shaped": margin})


# -- the predicates -------------------------------------------------------------------------


def _m2_worse_than_m1(runs: Mapping[str, Metrics], name: str) -> Reading:
    """m2's RMS error at least FACTOR times m1's (the unshaped runs: both references agree)."""
    numbers = _errors(runs, (name,))
    margins = {
        ref: Margin(
            f"{name} m2 / m1 rms error",
            _rms(runs[name].m2, shaped) / _rms(runs[name].m1, shaped),
            FACTOR,
            "x",
            above=True,
        )
        for ref, shaped in _REFERENCES
    }
    return Reading.from_margins(numbers, margins)


def _pid_fig6(groups: Groups, _: Mapping[str, float]) -> Reading:
    return _m2_worse_than_m1(groups["pid"], "pid_unshaped")


def _both_small(runs: Mapping[str, Metrics], shaped_run: str, unshaped_run: str) -> Reading:
    """Both masses of ``shaped_run`` track as well as m1 does without shaping."""
    numbers = _errors(runs, (unshaped_run, shaped_run))
    margins = {
        ref: Margin(
            f"{shaped_run} larger rms error / {unshaped_run} m1's",
            max(_rms(runs[shaped_run].m1, s), _rms(runs[shaped_run].m2, s))
            / _rms(runs[unshaped_run].m1, s),
            1.0,
            "x",
            above=False,
        )
        for ref, s in _REFERENCES
    }
    return Reading.from_margins(numbers, margins)


def _pid_fig7(groups: Groups, _: Mapping[str, float]) -> Reading:
    return _both_small(groups["pid"], "pid_zv", "pid_unshaped")


def _pid_m2_reduced(groups: Groups, _: Mapping[str, float]) -> Reading:
    runs = groups["pid"]
    numbers = _errors(runs, ("pid_unshaped", "pid_zv"))
    margins = {
        ref: Margin(
            "pid_unshaped / pid_zv m2 rms error",
            _rms(runs["pid_unshaped"].m2, s) / _rms(runs["pid_zv"].m2, s),
            FACTOR,
            "x",
            above=True,
        )
        for ref, s in _REFERENCES
    }
    return Reading.from_margins(numbers, margins)


def _smc_fig8(groups: Groups, _: Mapping[str, float]) -> Reading:
    return _both_small(groups["smc"], "smc_zvd", "smc_unshaped")


def _smc_beats_pid(groups: Groups, _: Mapping[str, float]) -> Reading:
    runs = groups["shaped"]
    numbers = _errors(runs, ("pid_zv", "smc_zvd"))
    margins = {
        ref: tightest(
            *(
                Margin(
                    f"pid_zv / smc_zvd {m} rms error",
                    _rms(getattr(runs["pid_zv"], m), s) / _rms(getattr(runs["smc_zvd"], m), s),
                    FACTOR,
                    "x",
                    above=True,
                )
                for m in ("m1", "m2")
            )
        )
        for ref, s in _REFERENCES
    }
    return Reading.from_margins(numbers, margins)


def _command_within(runs: Mapping[str, Metrics], names: tuple[str, ...]) -> Reading:
    """Every run's command, before the clamp, within the paper's limit."""
    numbers: dict[str, float] = {}
    margins = []
    for name in names:
        effort = runs[name].effort
        peak = _peak_command(runs[name], name)
        numbers[f"{name} peak command before the clamp [N]"] = peak
        numbers[f"{name} peak effort applied [N]"] = effort.peak
        numbers[f"{name} time at the limit [ms]"] = effort.saturated_ms
        margins.append(Margin(f"{name} peak command", peak, PAPER_UMAX_N, "N", above=False))
    numbers["limit (Table I) [N]"] = PAPER_UMAX_N
    return _agreeing(numbers, tightest(*margins))


def _smc_fig9(groups: Groups, _: Mapping[str, float]) -> Reading:
    return _command_within(groups["smc"], ("smc_zvd",))


def _lambda_runs(groups: Groups, lambdas: Mapping[str, float]) -> list[tuple[float, str]]:
    """The lambda group's runs as (lambda, name), smallest lambda first."""
    return sorted((lambdas[name], name) for name in groups["lambda"])


def _lambda_1000(groups: Groups, lambdas: Mapping[str, float]) -> Reading:
    paper = [name for lam, name in _lambda_runs(groups, lambdas) if lam == PAPER_LAMBDA]
    if not paper:
        raise ShapedControlError(f"the lambda group has no run with lambda = {PAPER_LAMBDA:g}")
    return _command_within(groups["lambda"], (paper[0],))


def _lambda_m1(groups: Groups, lambdas: Mapping[str, float]) -> Reading:
    runs = groups["lambda"]
    order = _lambda_runs(groups, lambdas)
    errors = [runs[name].m1.rms_error for _, name in order]
    numbers = {
        f"m1 rms error at lambda={lam:g} [mm]": _mm(e)
        for (lam, _), e in zip(order, errors, strict=True)
    }
    fall = min(100 * _reduction(earlier, later) for earlier, later in pairwise(errors))
    margin = Margin("smallest fall of m1's rms error to the next lambda", fall, 0.0, "%", True)
    return _agreeing(numbers, margin, fall > 0.0)  # unshaped runs: both references agree


def _lambda_m2(groups: Groups, lambdas: Mapping[str, float]) -> Reading:
    runs = groups["lambda"]
    order = _lambda_runs(groups, lambdas)
    numbers: dict[str, float] = {}
    margins = []
    for what, get in (
        ("m2 rms error", lambda m: m.m2.rms_error),
        ("m2 residual deflection", lambda m: m.residual.residual_vibration),
    ):
        values = [get(runs[name]) for _, name in order]
        numbers.update(
            {
                f"{what} at lambda={lam:g} [mm]": _mm(v)
                for (lam, _), v in zip(order, values, strict=True)
            }
        )
        best_gain = max(_reduction(values[0], v) for v in values[1:])
        numbers[f"{what}: largest reduction over lambda={order[0][0]:g} [%]"] = 100 * best_gain
        line = 100 * NO_IMPROVEMENT
        margins.append(Margin(f"{what}: largest reduction", 100 * best_gain, line, "%", False))
    worst = tightest(*margins)
    return _agreeing(numbers, worst, all(m.value < m.line for m in margins))


def _smc_fig12(groups: Groups, _: Mapping[str, float]) -> Reading:
    runs = groups["smc"]
    base = _m2_worse_than_m1(runs, "smc_unshaped")
    unshaped = runs["smc_unshaped"].residual.residual_vibration
    shaped = runs["smc_zvd"].residual.residual_vibration
    oscillates = unshaped >= (1.0 - ELIMINATED) ** -1 * shaped
    numbers = {
        **base.numbers,
        "smc_unshaped m2 residual deflection [mm]": _mm(unshaped),
        "smc_zvd m2 residual deflection [mm]": _mm(shaped),
    }
    ratio = Margin(
        "smc_unshaped / smc_zvd m2 residual deflection",
        unshaped / shaped if shaped > 0.0 else float("inf"),
        (1.0 - ELIMINATED) ** -1,
        "x",
        above=True,
    )
    margins = {ref: tightest(m, ratio) for ref, m in base.margins.items()}
    return Reading(numbers, base.raw and oscillates, base.shaped and oscillates, margins)


def _reductions(groups: Groups, pairs: tuple[tuple[str, str, str], ...]) -> Reading:
    """Residual deflection of m2 cut by ELIMINATED in every (group, unshaped, shaped) pair."""
    numbers: dict[str, float] = {}
    margins = []
    for group, before_run, after_run in pairs:
        runs = groups[group]
        before = runs[before_run].residual.residual_vibration
        after = runs[after_run].residual.residual_vibration
        numbers[f"{before_run} m2 residual deflection [mm]"] = _mm(before)
        numbers[f"{after_run} m2 residual deflection [mm]"] = _mm(after)
        numbers[f"{after_run} reduction [%]"] = 100 * _reduction(before, after)
        cut = 100 * _reduction(before, after)
        margins.append(Margin(f"{after_run} reduction", cut, 100 * ELIMINATED, "%", above=True))
    return _agreeing(numbers, tightest(*margins))  # the deflection x2 - x1 needs no reference


def _conclusion(groups: Groups, _: Mapping[str, float]) -> Reading:
    return _reductions(
        groups, (("pid", "pid_unshaped", "pid_zv"), ("smc", "smc_unshaped", "smc_zvd"))
    )


def _independent_design(groups: Groups, _: Mapping[str, float]) -> Reading:
    return _reductions(
        groups,
        (
            ("pid", "pid_unshaped", "pid_zv"),
            ("pid", "pid_unshaped", "pid_zvd"),
            ("smc", "smc_unshaped", "smc_zv"),
            ("smc", "smc_unshaped", "smc_zvd"),
        ),
    )


#: The ends of Table II, each a scenario file of the same controller and shaper.
TABLE_II_ENDS = (
    "smc_zvd_m1_2kg", "smc_zvd_m1_8kg", "smc_zvd_k1_1", "smc_zvd_k1_10",
    "smc_zvd_b1_0_5", "smc_zvd_b1_1_3",
)  # fmt: skip


def _table2(groups: Groups, _: Mapping[str, float]) -> Reading:
    runs = groups["table2"]
    nominal = runs["smc_zvd"]
    numbers = _errors(runs, ("smc_zvd", *TABLE_II_ENDS))
    unshaped = runs["smc_unshaped"].residual.residual_vibration
    numbers["smc_unshaped m2 residual deflection [mm]"] = _mm(unshaped)
    cuts = []
    for end in TABLE_II_ENDS:
        deflection = runs[end].residual.residual_vibration
        numbers[f"{end} m2 residual deflection [mm]"] = _mm(deflection)
        cut = 100 * _reduction(unshaped, deflection)
        cuts.append(Margin(f"{end} reduction", cut, 100 * ELIMINATED, "%", above=True))
    margins, holds = {}, []
    for ref, shaped in _REFERENCES:
        worst = max(
            _rms(getattr(runs[end], m), shaped) / _rms(getattr(nominal, m), shaped)
            for end in TABLE_II_ENDS
            for m in ("m1", "m2")
        )
        numbers[f"worst end / nominal rms error vs {ref}"] = worst
        factor = Margin(f"worst end / nominal rms error vs {ref}", worst, ROBUST_FACTOR, "x", False)
        margins[ref] = tightest(factor, *cuts)
        holds.append(all(m.signed >= 0 for m in (*cuts, factor)))
    return Reading(numbers, *holds, margins)


def _pid_effort(groups: Groups, _: Mapping[str, float]) -> Reading:
    return _command_within(groups["pid"], ("pid_unshaped", "pid_zv", "pid_zvd"))


def _shaper_delay(groups: Groups, _: Mapping[str, float]) -> Reading:
    zv = groups["pid"]["pid_zv"].shaper_delay_s
    zvd = groups["smc"]["smc_zvd"].shaper_delay_s
    numbers = {
        "pid_zv shaper delay [s]": zv,
        "eq. 8 ZV duration [s]": PAPER_ZV_S,
        "smc_zvd shaper delay [s]": zvd,
        "eq. 16 ZVD duration [s]": PAPER_ZVD_S,
    }
    ok = abs(zv - PAPER_ZV_S) <= DELAY_TOLERANCE_S and abs(zvd - PAPER_ZVD_S) <= DELAY_TOLERANCE_S
    worst = tightest(
        Margin("|pid_zv delay - eq. 8|", 1e3 * abs(zv - PAPER_ZV_S), 1e3 * DELAY_TOLERANCE_S,
               "ms", above=False),
        Margin("|smc_zvd delay - eq. 16|", 1e3 * abs(zvd - PAPER_ZVD_S), 1e3 * DELAY_TOLERANCE_S,
               "ms", above=False),
    )  # fmt: skip
    return _agreeing(numbers, worst, ok)


_ELIM = f"{100 * ELIMINATED:.0f} %"
#: Every claim of the paper that the matrix checks, in the paper's order.
CLAIMS: tuple[Claim, ...] = (
    Claim(
        "shaper_delay", "Sec. II; eqs. 8 and 16",
        "It is important to note that the shaping process increases the rise time of the "
        "command by the duration of the shaper. [...] the ZV shaper is composed of two "
        "impulses separated by approximately 0.31 seconds.",
        f"the shaper's delay measured in the runs equals eq. 8's {PAPER_ZV_S} s (ZV) and "
        f"eq. 16's {PAPER_ZVD_S} s (ZVD) within {1e3 * DELAY_TOLERANCE_S:g} ms (one period)",
        ("pid", "smc"), _shaper_delay,
    ),
    Claim(
        "independent_design", "Sec. I-C",
        "This two-part design procedure implies that the feedback and command generator "
        "blocks can be designed independently of one another. This paper demonstrates that "
        "this simple design procedure is extremely effective.",
        f"each shaper (ZV, ZVD), designed from the hidden mode alone, cuts m2's residual "
        f"deflection |x2-x1| in the wait by at least {_ELIM} with either controller",
        ("pid", "smc"), _independent_design,
    ),
    Claim(
        "pid_effort", "Sec. IV-A, eq. 7",
        "such that: max |F(t)| < Flimit [...] which was set to 75 N. [...] the optimal PID "
        "gains were found to be: P=238, D=28, I=186.",
        f"the PID's command, before any clamp, stays within {PAPER_UMAX_N:g} N, shaped or not",
        ("pid",), _pid_effort,
    ),
    Claim(
        "pid_fig6", "Sec. IV-B, Fig. 6",
        "Notice that the PID control achieves good trajectory tracking for mass m1. [...] "
        "However mass m2 has significant tracking error because it is unobservable.",
        f"without shaping, m2's RMS tracking error is at least {FACTOR:g} times m1's",
        ("pid",), _pid_fig6,
    ),
    Claim(
        "pid_fig7", "Sec. IV-B, Fig. 7",
        "Notice that the errors in both masses are small over the course of the trajectory.",
        "with ZV, the RMS errors of both masses are no larger than m1's without shaping "
        "(Fig. 6's good tracking)",
        ("pid",), _pid_fig7,
    ),
    Claim(
        "pid_m2_reduced", "Sec. IV-B, Figs. 6-7",
        "Comparing Figs. 7 and 6 we see that the command generator plays a significant role "
        "in reducing the error of the unobservable mode.",
        f"ZV divides m2's RMS tracking error by at least {FACTOR:g}",
        ("pid",), _pid_m2_reduced,
    ),
    Claim(
        "lambda_m1", "Sec. V-A",
        "The larger the value of λ, the smaller the trajectory tracking error for x1.",
        "over the unshaped SMC's lambda sweep, m1's RMS error falls at every larger lambda",
        ("lambda",), _lambda_m1,
    ),
    Claim(
        "lambda_1000_effort", "Sec. V-A",
        "For the reduced-order system λ=1000 provided good tracking error without exceeding "
        "the actuator constraints.",
        f"at lambda = 1000 (unshaped SMC) the command, before the clamp, stays within "
        f"{PAPER_UMAX_N:g} N",
        ("lambda",), _lambda_1000,
    ),
    Claim(
        "smc_fig8", "Sec. V-A, Fig. 8",
        "Note that the system exhibits good tracking in both x1 and x2.",
        "with ZVD, the RMS errors of both masses are no larger than m1's with the unshaped "
        "SMC (Fig. 12's very good tracking)",
        ("smc",), _smc_fig8,
    ),
    Claim(
        "smc_beats_pid", "Sec. V-A, Figs. 7-8",
        "Furthermore, the tracking error is far superior to the PID case previously shown "
        "in Fig. 7.",
        f"SMC + ZVD's RMS errors of both masses are at most 1/{FACTOR:g} of PID + ZV's",
        ("shaped",), _smc_beats_pid,
    ),
    Claim(
        "smc_fig9", "Sec. V-A, Fig. 9",
        "Also note that the actuator effort remains with the prescribed bounds of 75 N.",
        f"SMC + ZVD's command, before the clamp, stays within {PAPER_UMAX_N:g} N (the effort "
        "applied cannot exceed it: the actuator clamps it)",
        ("smc",), _smc_fig9,
    ),
    Claim(
        "table2_robust", "Sec. V-A, Figs. 10-11",
        "The results clearly show that the control system is robust to parameter variation.",
        f"at every end of Table II (m1, k1, b1), with the same SMC + ZVD, the RMS errors of "
        f"both masses stay within {ROBUST_FACTOR:g} times the nominal ones and m2's residual "
        f"deflection stays at least {_ELIM} below the unshaped SMC's",
        ("table2",), _table2,
    ),
    Claim(
        "smc_fig12", "Sec. V-B, Fig. 12",
        "Mass m1 has very good tracking, but mass m2 shows large error and oscillation.",
        f"without shaping, m2's RMS error is at least {FACTOR:g} times m1's, and its residual "
        f"deflection at least {1 / (1 - ELIMINATED):g} times that with ZVD",
        ("smc",), _smc_fig12,
    ),
    Claim(
        "lambda_m2", "Sec. V-B",
        "In addition, increasing the value of λ will not improve tracking in the "
        "unobservable mode.",
        f"no larger lambda of the sweep lowers m2's RMS error or residual deflection by "
        f"{100 * NO_IMPROVEMENT:.0f} % or more from the smallest lambda's",
        ("lambda",), _lambda_m2,
    ),
    Claim(
        "conclusion", "Sec. VI (and the abstract)",
        "For both of these control schemes, command shaping effectively eliminated the "
        "vibration from the unobservable mode.",
        f"the paper's shapers (PID + ZV, SMC + ZVD) cut m2's residual deflection |x2-x1| in "
        f"the wait by at least {_ELIM}",
        ("pid", "smc"), _conclusion,
    ),
)  # fmt: skip
