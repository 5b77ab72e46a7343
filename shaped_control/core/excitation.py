"""Bounded excitation and verification moves for a joint the package does not own.

A robot's joint is commanded only inside what its user gave: a position span, a velocity
limit and an acceleration limit (``JointLimits``). A move here is a trapezoidal velocity
profile (a triangle when the distance is short) sampled every ``dt_s``: its first
differences are means of the velocity over a period and its second differences are
triangle-weighted means of the acceleration, so the samples keep both limits as the
profile does. Shaping with a shaper of positive impulses is a convex combination of
delayed samples, so a shaped move keeps the span and both limits too. Every plan is
checked sample by sample (``check_within``) before anything is sent; a plan that fails
the check is refused, never clipped. No ROS import.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from shaped_control.core.discrete import DiscreteShaper
from shaped_control.core.errors import ConfigError, require_non_negative, require_positive
from shaped_control.core.joint_shapers import StreamBank

#: The command interfaces a robot's joint is commanded through, and each one's topic name.
INTERFACES = {"commands": "commands", "joint_trajectory": "joint_trajectory"}
#: The limits a plan is designed to, as a fraction of the given ones: rounding in the
#: samples can then never cross the given limits.
DESIGN_MARGIN = 1.0 - 1e-6
#: Rounding allowed by the check, in units of the largest position's spacing (eps).
_ROUNDING_ULPS = 8.0


@dataclass(frozen=True)
class JointCommand:
    """Which joint, through which interface, paced by which JointState topic, how often.

    ``interface``: ``commands`` (Float64MultiArray, one value per joint of ``joints``) or
    ``joint_trajectory``; ``dt_s``: the period of the commanded samples.
    """

    joint: str
    joints: tuple[str, ...]
    interface: str
    controller: str
    state_topic: str
    dt_s: float

    @property
    def command_topic(self) -> str:
        """Where the commands go: ``/<controller>/commands`` or ``.../joint_trajectory``."""
        return f"/{self.controller}/{INTERFACES[self.interface]}"


@dataclass(frozen=True)
class JointLimits:
    """What the joint may be commanded: ``low <= position <= high``, |v| and |a| at most."""

    low: float
    high: float
    max_velocity: float
    max_acceleration: float

    @classmethod
    def checked(
        cls, span: Sequence[float], max_velocity: float, max_acceleration: float
    ) -> JointLimits:
        """The limits of ``--span LOW HIGH``, ``--max-velocity`` and ``--max-acceleration``.

        Raises ConfigError naming the option for a value that is not finite, a limit that
        is not positive or a span that is empty or inverted.
        """
        low, high = (float(value) for value in span)
        for name, value in (("--span", low), ("--span", high)):
            if not math.isfinite(value):
                raise ConfigError(f"{name} {low!r} {high!r}: {value!r} is not finite")
        if not low < high:
            raise ConfigError(f"--span {low!r} {high!r} is inverted or empty: expected LOW < HIGH")
        velocity = _finite_positive("--max-velocity", max_velocity)
        acceleration = _finite_positive("--max-acceleration", max_acceleration)
        return cls(low, high, velocity, acceleration)

    def require_inside(self, position: float, what: str) -> float:
        """``position`` if it is inside the span; ConfigError naming ``what`` otherwise."""
        if not (math.isfinite(position) and self.low <= position <= self.high):
            raise ConfigError(
                f"{what}={position!r} is outside --span {self.low!r} {self.high!r}: "
                "nothing was sent"
            )
        return float(position)


def _finite_positive(name: str, value: float) -> float:
    if not math.isfinite(value):
        raise ConfigError(f"{name} {value!r} is not finite: expected a finite number > 0")
    return require_positive(name, value)


def move(start: float, end: float, limits: JointLimits, dt_s: float) -> np.ndarray:
    """Samples every ``dt_s`` of a rest-to-rest move from ``start`` to ``end`` within ``limits``.

    Trapezoidal velocity (triangular when short), at the limits times DESIGN_MARGIN; the
    first sample is ``start``, the last exactly ``end``, at rest.
    """
    require_positive("dt_s", dt_s, "a move")
    distance = abs(end - start)
    v = limits.max_velocity * DESIGN_MARGIN
    a = limits.max_acceleration * DESIGN_MARGIN
    if distance == 0.0:
        return np.array([float(start)])
    if distance >= v * v / a:
        ramp_s, coast_s = v / a, (distance - v * v / a) / v
    else:
        ramp_s, coast_s = math.sqrt(distance / a), 0.0
    peak = a * ramp_s
    total_s = 2.0 * ramp_s + coast_s
    t = np.minimum(np.arange(math.ceil(total_s / dt_s) + 1) * dt_s, total_s)
    speeding = 0.5 * a * np.minimum(t, ramp_s) ** 2
    coasting = peak * np.clip(t - ramp_s, 0.0, coast_s)
    braking_s = np.clip(t - ramp_s - coast_s, 0.0, ramp_s)
    braking = peak * braking_s - 0.5 * a * braking_s**2
    covered = np.minimum(speeding + coasting + braking, distance)
    samples = start + math.copysign(1.0, end - start) * covered
    samples[-1] = end
    return samples


def wait(position: float, duration_s: float, dt_s: float) -> np.ndarray:
    """Samples every ``dt_s`` holding ``position`` for ``duration_s`` (at least one)."""
    count = max(1, math.ceil(require_non_negative("duration_s", duration_s) / dt_s))
    return np.full(count, float(position))


def shaped(samples: np.ndarray, shaper: DiscreteShaper | None, extra: int) -> np.ndarray:
    """``samples`` then ``extra`` holds of the last, through ``shaper`` (None: as they are).

    The shaper is the command shaper's own streaming one (core/joint_shapers), starting
    at rest on the first sample.
    """
    padded = np.concatenate((samples, np.full(extra, samples[-1])))
    if shaper is None:
        return padded
    bank = StreamBank([shaper])
    return np.array([bank.step([value])[0] for value in padded])


def check_within(samples: np.ndarray, limits: JointLimits, dt_s: float, what: str) -> None:
    """Raise ConfigError naming the first sample of ``samples`` outside ``limits``.

    The samples start and end at rest (the joint is still before and after them): the
    first and last differences are taken against a held sample.
    """
    given = np.asarray(samples, dtype=float)
    outside = np.flatnonzero((given < limits.low) | (given > limits.high) | ~np.isfinite(given))
    if outside.size:
        k = int(outside[0])
        raise ConfigError(
            f"{what}: sample {k} = {float(given[k])!r} leaves the span: nothing was sent"
        )
    p = np.concatenate(([given[0]], given, [given[-1]]))
    scale = _ROUNDING_ULPS * np.spacing(max(1.0, float(np.max(np.abs(p)))))
    velocity = np.abs(np.diff(p)) / dt_s
    over = np.flatnonzero(velocity > limits.max_velocity + scale / dt_s)
    if over.size:
        raise ConfigError(
            f"{what}: velocity {float(velocity[over[0]])!r} at sample {int(over[0])} exceeds "
            f"--max-velocity {limits.max_velocity!r}: nothing was sent"
        )
    acceleration = np.abs(np.diff(p, 2)) / dt_s**2
    over = np.flatnonzero(acceleration > limits.max_acceleration + 4.0 * scale / dt_s**2)
    if over.size:
        raise ConfigError(
            f"{what}: acceleration {float(acceleration[over[0]])!r} at sample {int(over[0])} "
            f"exceeds --max-acceleration {limits.max_acceleration!r}: nothing was sent"
        )


@dataclass
class Plan:
    """A sequence of samples every ``dt_s`` and the named windows in it (sample slices)."""

    dt_s: float
    samples: list[np.ndarray] = field(default_factory=list)
    marks: dict[str, int] = field(default_factory=dict)

    @property
    def length(self) -> int:
        """Samples so far."""
        return sum(len(part) for part in self.samples)

    @property
    def end(self) -> float:
        """The last position."""
        return float(self.samples[-1][-1])

    def add(self, part: np.ndarray, mark: str | None = None) -> None:
        """Append ``part``; ``mark`` names the index of its first sample."""
        if mark is not None:
            self.marks[mark] = self.length
        self.samples.append(np.asarray(part, dtype=float))

    def positions(self) -> np.ndarray:
        """Every sample, in order."""
        return np.concatenate(self.samples)


def target(start: float, distance: float, limits: JointLimits) -> float:
    """``start`` moved by ``distance`` toward the side of the span with more room, kept in it."""
    require_positive("distance", distance, "a move")
    if limits.high - start >= start - limits.low:
        return min(start + distance, limits.high)
    return max(start - distance, limits.low)


def excitation_plan(
    start: float, limits: JointLimits, dt_s: float, distance: float, quiet_s: float
) -> Plan:
    """One move of ``distance`` (toward the roomier side) and a quiet wait of ``quiet_s``.

    Mark ``end``: the first sample of the quiet wait (the free response identified).
    """
    plan = Plan(dt_s)
    end = target(limits.require_inside(start, "the joint's position"), distance, limits)
    plan.add(move(start, end, limits, dt_s))
    plan.add(wait(plan.end, quiet_s, dt_s), "end")
    check_within(plan.positions(), limits, dt_s, "the excitation")
    return plan


@dataclass(frozen=True)
class VerifyTiming:
    """The verification's waits (s): before it, after each return, and the shared window.

    The window of every move starts ``margin_s`` after the move and the longest shaper's
    delay, and lasts ``window_s``: one window for every shaper compared.
    """

    settle_s: float
    window_s: float
    margin_s: float = 0.5
    gap_s: float = 2.0


def verification_plan(
    start: float,
    limits: JointLimits,
    distance: float,
    shapers: Mapping[str, DiscreteShaper],
    timing: VerifyTiming,
) -> Plan:
    """The same move shaped by each of ``shapers`` (each returned, shaped), then unshaped.

    The first shaper of ``shapers`` shapes the returns. Marks: ``<name>`` at the start of
    each measured move (``unshaped`` last); every window is ``window_slice`` of the mark.
    """
    dt_s = next(iter(shapers.values())).dt_s
    end = target(limits.require_inside(start, "the joint's position"), distance, limits)
    out, back = move(start, end, limits, dt_s), move(end, start, limits, dt_s)
    longest = max(_delay_samples(shaper) for shaper in shapers.values())
    measured = len(out) + longest + math.ceil((timing.margin_s + timing.window_s) / dt_s)
    returning = next(iter(shapers.values()))
    plan = Plan(dt_s)
    plan.add(wait(start, timing.settle_s, dt_s), "settle")
    for name, shaper in (*shapers.items(), ("unshaped", None)):
        plan.add(shaped(out, shaper, measured - len(out)), name)
        if shaper is not None:
            plan.add(shaped(back, returning, _delay_samples(returning)))
            plan.add(wait(start, timing.gap_s, dt_s))
    plan.marks["window_start"] = len(out) + longest + math.ceil(timing.margin_s / dt_s)
    plan.marks["window_length"] = math.ceil(timing.window_s / dt_s)
    check_within(plan.positions(), limits, dt_s, "the verification")
    return plan


def _delay_samples(shaper: DiscreteShaper) -> int:
    """Samples from a shaper's first impulse to its last."""
    return int(shaper.delays[-1])


def window_slice(plan: Plan, name: str) -> slice:
    """The samples of the shared window of the move marked ``name``."""
    first = plan.marks[name] + plan.marks["window_start"]
    return slice(first, first + plan.marks["window_length"])
