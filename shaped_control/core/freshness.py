"""The freshness rule: which stamped inputs a node may act on, judged on its own clock.

Every input of every node is judged by one of two rules, both with a past and a future
bound, so that no stamp, however wrong, can freeze a node or make it act on old data:

- Realtime (``Window``): a stamp is fresh while ``now - max_age <= stamp <= now + max_lead``
  on the node's clock. Older is stale; further ahead is refused (a stamp from the future
  would otherwise hide every later real sample behind it).
- Lockstep (``StepGate``): time advances on the grid ``k * period`` one step at a time. A
  node accepts the next step, a repeat of the current step (a re-send), and nothing else:
  a stamp off the grid, ahead by more than one step or behind is refused. A stream that
  really moved (a restarted plant, a looped replay, a lost step) is told from one stray
  message by persistence: ``RESYNC_AFTER`` refused messages in a row that follow each
  other (same step or the next) make the gate accept the stream's step as its new one.

The rules are pure (integers in, verdicts out): the nodes own the clocks and the logging.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from shaped_control.core.errors import ConfigError

#: Refused messages in a row, following each other, that re-synchronise a step gate.
RESYNC_AFTER = 3


class Verdict(enum.Enum):
    """What a rule says of one stamp."""

    FRESH = "fresh"  # act on it
    REPEAT = "repeat"  # lockstep: the current step again (a re-send): answer it again
    RESYNC = "resync"  # lockstep: the stream moved; this step is the new current one
    STALE = "stale"  # older than the past bound (or behind the current step)
    AHEAD = "ahead"  # beyond the future bound (or more than one step ahead)
    OFF_STEP = "off_step"  # lockstep: not on the step grid

    @property
    def accepted(self) -> bool:
        """Whether a node acts on the message (steps, or answers a re-send)."""
        return self in (Verdict.FRESH, Verdict.REPEAT, Verdict.RESYNC)


@dataclass(frozen=True)
class Window:
    """Realtime: fresh while ``now - max_age_ns <= stamp <= now + max_lead_ns``."""

    max_age_ns: int
    max_lead_ns: int

    def __post_init__(self) -> None:
        if self.max_age_ns <= 0 or self.max_lead_ns < 0:
            raise ConfigError(
                f"freshness window max_age_ns={self.max_age_ns!r}, "
                f"max_lead_ns={self.max_lead_ns!r} is invalid: expected age > 0, lead >= 0"
            )

    def judge(self, stamp_ns: int, now_ns: int) -> Verdict:
        """FRESH, STALE or AHEAD for ``stamp_ns`` on a clock that reads ``now_ns``."""
        age_ns = now_ns - stamp_ns
        if age_ns > self.max_age_ns:
            return Verdict.STALE
        if age_ns < -self.max_lead_ns:
            return Verdict.AHEAD
        return Verdict.FRESH

    def admit(self, stamp_ns: int, kept_ns: int | None, now_ns: int) -> Verdict:
        """The verdict on a sample that would replace the one stamped ``kept_ns`` (None: none).

        FRESH only if fresh and newer than the kept sample while that is still fresh: a
        kept sample that left the window (a clock jump) no longer blocks newer ones.
        """
        verdict = self.judge(stamp_ns, now_ns)
        if (
            verdict is Verdict.FRESH
            and kept_ns is not None
            and stamp_ns <= kept_ns
            and self.judge(kept_ns, now_ns) is Verdict.FRESH
        ):
            return Verdict.STALE
        return verdict


class StepGate:
    """Lockstep: accepts the next step of the grid ``k * period_ns`` and repeats of the last.

    ``current_ns`` is the last accepted step (None before the first: any step on the grid
    is accepted then). See the module docstring for the rule and the re-synchronisation.
    """

    def __init__(self, period_ns: int, resync_after: int = RESYNC_AFTER) -> None:
        if period_ns <= 0 or resync_after < 1:
            raise ConfigError(
                f"step gate period_ns={period_ns!r}, resync_after={resync_after!r} is "
                "invalid: expected both > 0"
            )
        self.period_ns = period_ns
        self.resync_after = resync_after
        self.current_ns: int | None = None
        self._refused_ns: int | None = None  # the last refused stamp on the grid
        self._refused_run = 0  # refused stamps in a row that follow each other

    def reset(self) -> None:
        """Forget the current step: the next step on the grid is accepted as the first."""
        self.current_ns = None
        self._refused_ns, self._refused_run = None, 0

    def judge(self, stamp_ns: int) -> Verdict:
        """The verdict on ``stamp_ns``; an accepted stamp becomes the current step."""
        if stamp_ns % self.period_ns:
            return Verdict.OFF_STEP
        current = self.current_ns
        if current is None or stamp_ns == current + self.period_ns:
            return self._accept(stamp_ns, Verdict.FRESH)
        if stamp_ns == current:
            self._refused_ns, self._refused_run = None, 0
            return Verdict.REPEAT
        last = self._refused_ns
        follows = last is not None and 0 <= stamp_ns - last <= self.period_ns
        self._refused_run = self._refused_run + 1 if follows else 1
        self._refused_ns = stamp_ns
        if self._refused_run >= self.resync_after:
            return self._accept(stamp_ns, Verdict.RESYNC)
        return Verdict.AHEAD if stamp_ns > current else Verdict.STALE

    def _accept(self, stamp_ns: int, verdict: Verdict) -> Verdict:
        self.current_ns = stamp_ns
        self._refused_ns, self._refused_run = None, 0
        return verdict


__all__ = ["RESYNC_AFTER", "StepGate", "Verdict", "Window"]
