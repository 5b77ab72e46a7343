"""The freshness rule: which stamped inputs a node may act on, judged on its own clock.

Every input of every node is judged by one of two rules, both with a past and a future
bound, so that no stamp, however wrong, can freeze a node or make it act on old data:

- Realtime (``Window``): a stamp is fresh while ``now - max_age <= stamp <= now + max_lead``
  on the node's clock. Older is stale; further ahead is refused (a stamp from the future
  would otherwise hide every later real sample behind it).
- Lockstep (``classify_step``, ``StepGate``): time advances on the grid ``k * period`` one
  step at a time, from step 0 (t = 0). ``classify_step`` places a stamp against a node's
  current step: off the grid, behind, the current step again (a re-send), the next step,
  or further ahead. Before any step the current one is "before step 0", so the next is
  step 0: a stray message that comes before the run starts is ahead, and refused, not
  taken as the run's first step. Every lockstep input is judged by it: the step gate
  accepts the next step and repeats, the plant the effort of the state it sent, the
  controller a reference up to the next step. A stream that really moved (a restarted
  plant, a looped replay, a lost step, a node that joins a running loop) is told from one
  stray message by persistence: ``RESYNC_AFTER`` refused messages in a row that follow
  each other (same step or the next) make the gate accept the stream's step as its new
  one.

The rules are pure (integers in, verdicts out): the nodes own the clocks and the logging.
Both rules say what they found in one enum, :class:`StampVerdict`; its refusing verdicts
are the stamp reasons a node counts its drops by.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from shaped_control.core.errors import ConfigError

#: Refused messages in a row, following each other, that re-synchronise a step gate.
RESYNC_AFTER = 3


class StampVerdict(enum.Enum):
    """What a freshness rule says of one stamp."""

    FRESH = "fresh"  # act on it
    REPEAT = "repeat"  # lockstep: the current step again (a re-send): answer it again
    RESYNC = "resync"  # lockstep: the stream moved; this step is the new current one
    STALE = "stale"  # older than the past bound (or behind the current step)
    AHEAD = "ahead"  # beyond the future bound (or more than one step ahead)
    OFF_STEP = "off_step"  # lockstep: not on the step grid

    @property
    def accepted(self) -> bool:
        """Whether a node acts on the message (steps, or answers a re-send)."""
        return self in _ACCEPTED


#: The verdicts a node acts on (a tuple built once: ``accepted`` is asked once a message).
_ACCEPTED = (StampVerdict.FRESH, StampVerdict.REPEAT, StampVerdict.RESYNC)


def classify_step(stamp_ns: int, current_ns: int | None, period_ns: int) -> StampVerdict:
    """Where ``stamp_ns`` lies on the grid ``k * period_ns`` against the step ``current_ns``.

    OFF_STEP off the grid; FRESH for the next step; REPEAT for the current step; AHEAD
    beyond the next step; STALE behind the current one. No current step (None) is the step
    before step 0: step 0 is the next. A ``current_ns`` off the grid (the controller's -1:
    no step answered yet) has no repeat and no next step: only STALE and AHEAD around it.
    """
    if stamp_ns % period_ns:
        return StampVerdict.OFF_STEP
    if current_ns is None:
        current_ns = -period_ns
    if stamp_ns == current_ns + period_ns:
        return StampVerdict.FRESH
    if stamp_ns == current_ns:
        return StampVerdict.REPEAT
    return StampVerdict.AHEAD if stamp_ns > current_ns else StampVerdict.STALE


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

    def judge(self, stamp_ns: int, now_ns: int) -> StampVerdict:
        """FRESH, STALE or AHEAD for ``stamp_ns`` on a clock that reads ``now_ns``."""
        age_ns = now_ns - stamp_ns
        if age_ns > self.max_age_ns:
            return StampVerdict.STALE
        if age_ns < -self.max_lead_ns:
            return StampVerdict.AHEAD
        return StampVerdict.FRESH

    def admit(self, stamp_ns: int, kept_ns: int | None, now_ns: int) -> StampVerdict:
        """The verdict on a sample that would replace the one stamped ``kept_ns`` (None: none).

        FRESH only if fresh and newer than the kept sample while that is still fresh: a
        kept sample that left the window (a clock jump) no longer blocks newer ones.
        """
        verdict = self.judge(stamp_ns, now_ns)
        if (
            verdict is StampVerdict.FRESH
            and kept_ns is not None
            and stamp_ns <= kept_ns
            and self.judge(kept_ns, now_ns) is StampVerdict.FRESH
        ):
            return StampVerdict.STALE
        return verdict


class StepGate:
    """Lockstep: accepts the next step of the grid ``k * period_ns`` and repeats of the last.

    ``current_ns`` is the last accepted step (None before the first: step 0 is accepted at
    once, another step only by re-synchronisation). See the module docstring for the rule.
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
        """Forget the current step: as before the first (step 0 next)."""
        self.current_ns = None
        self._refused_ns, self._refused_run = None, 0

    def judge(self, stamp_ns: int) -> StampVerdict:
        """The verdict on ``stamp_ns``; an accepted stamp becomes the current step."""
        current = self.current_ns
        if current is not None and stamp_ns == current + self.period_ns:
            # the usual case, once a message: the next step (the current one is on the grid)
            self.current_ns = stamp_ns
            self._refused_ns, self._refused_run = None, 0
            return StampVerdict.FRESH
        verdict = classify_step(stamp_ns, current, self.period_ns)
        if verdict is StampVerdict.OFF_STEP:
            return verdict
        if verdict is StampVerdict.FRESH:
            return self._accept(stamp_ns, verdict)
        if verdict is StampVerdict.REPEAT:
            self._refused_ns, self._refused_run = None, 0
            return verdict
        last = self._refused_ns
        follows = last is not None and 0 <= stamp_ns - last <= self.period_ns
        self._refused_run = self._refused_run + 1 if follows else 1
        self._refused_ns = stamp_ns
        if self._refused_run >= self.resync_after:
            return self._accept(stamp_ns, StampVerdict.RESYNC)
        return verdict

    def _accept(self, stamp_ns: int, verdict: StampVerdict) -> StampVerdict:
        self.current_ns = stamp_ns
        self._refused_ns, self._refused_run = None, 0
        return verdict


__all__ = ["RESYNC_AFTER", "StampVerdict", "StepGate", "Window", "classify_step"]
