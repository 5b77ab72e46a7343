"""The loop's lateness: how long after its state's stamp an effort reaches the plant.

A realtime plant stamps each state with the time its tick was scheduled for, and the
controller stamps its effort with the stamp of the state it answers, so on the plant's
clock ``arrival - stamp`` is the whole loop: the tick's own lateness, the state's
publication, the controller and both hops. ``Lateness`` keeps the last ``capacity``
values in a fixed ring (no allocation per effort) and summarises them as quantiles for a
status; a status takes the values since the one before.
"""

from __future__ import annotations

import math

import numpy

#: The keys of a summary (µs, and how many efforts it covers).
KEYS = ("lateness_p50_us", "lateness_p99_us", "lateness_max_us", "lateness_efforts")


class Lateness:
    """The lateness of the first effort answering each state, over a ring of ``capacity``.

    An effort answers a state if its stamp is on the grid of control periods
    (``period_ns``) through the latest state's stamp and not after it; only the first
    answer of a state counts (a repeat, and an answer older than one already counted,
    do not). A controller's own effort at a time-out, stamped with its clock, is on no
    state's grid. The latest state going back in time (a clock jump) starts afresh.
    """

    def __init__(self, capacity: int, period_ns: int) -> None:
        if capacity < 1 or period_ns < 1:
            raise ValueError(f"capacity={capacity}, period_ns={period_ns}: both must be >= 1")
        self._ring = numpy.zeros(capacity, dtype=numpy.int64)
        self._period_ns = period_ns
        self._count = 0  # values added since the last summary
        self._next = 0  # the ring's slot for the next value
        self._answered_ns = -1  # the stamp of the last state whose answer counted

    def arrived(self, stamp_ns: int, now_ns: int, state_ns: int) -> bool:
        """An effort stamped ``stamp_ns`` came at ``now_ns``; ``state_ns``: the latest state.

        Returns whether it counted (the first answer of a state).
        """
        if state_ns < self._answered_ns:  # the states' time went back
            self._answered_ns = -1
        behind = state_ns - stamp_ns
        if stamp_ns <= self._answered_ns or behind < 0 or behind % self._period_ns:
            return False
        self._answered_ns = stamp_ns
        self.add(now_ns - stamp_ns)
        return True

    def add(self, lateness_ns: int) -> None:
        """Keep one value (ns); the ring overwrites its oldest when full."""
        self._ring[self._next] = lateness_ns
        self._next = (self._next + 1) % len(self._ring)
        self._count += 1

    def values_ns(self) -> numpy.ndarray:
        """The values kept since the last summary, oldest first (a copy)."""
        held = min(self._count, len(self._ring))
        return numpy.roll(self._ring, -self._next)[len(self._ring) - held :]

    def summary_us(self) -> dict[str, float]:
        """p50, p99 and max (µs) of the values kept, and how many came; starts anew.

        Quantiles are numpy's (linear interpolation); NaN when no effort counted.
        """
        values = self.values_ns()
        came = self._count
        self._count = 0
        if len(values) == 0:
            return dict(zip(KEYS, (math.nan, math.nan, math.nan, 0.0), strict=True))
        p50, p99 = (float(q) / 1e3 for q in numpy.percentile(values, [50.0, 99.0]))
        return dict(zip(KEYS, (p50, p99, float(values.max()) / 1e3, float(came)), strict=True))
