"""The QoS with which to meet recorded or discovered publishers: one rule for record and replay.

A subscription (the recorder) or a publisher that stands in for the original ones (replay)
is reliable only if every original publisher offered reliable, and transient-local only if
every one offered it; otherwise a reliable or latched endpoint would not match them all.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from shaped_control.bag.writer import OfferedQos

__all__ = ["subscription_qos"]


def subscription_qos(offered: Sequence[OfferedQos], depth: int) -> QoSProfile:
    """Keep-last ``depth``; reliable if all ``offered`` are (or none is known), latched if all."""
    reliable = all(q.reliability == "reliable" for q in offered)
    latched = bool(offered) and all(q.durability == "transient_local" for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
