"""The work of `recommend` beyond ``core.recommend``: the other types' best shapers."""

from __future__ import annotations

from shaped_control.commands.recommend.report import percent
from shaped_control.core.recommend import Design, Recommendation
from shaped_control.core.shapers import Shaper


def other_shapers(recommendation: Recommendation) -> dict[str, Shaper]:
    """The best shaper of every other type that was searched, labelled for the figure."""
    shapers = {}
    for c in recommendation.candidates:
        if c.type in (recommendation.type, "none") or not c.params:
            continue
        label = f"{c.type}: {c.duration_s:.3f} s, worst V {percent(c.worst_vibration)} %"
        shapers[label] = Design(c.type, c.params).build()
    return shapers
