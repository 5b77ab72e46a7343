"""The QoS with which to meet recorded or discovered publishers: one rule for record and replay.

A subscription (the recorder) or a publisher that stands in for the original ones (replay)
is reliable only if every original publisher offered reliable, and transient-local only if
every one offered it; otherwise a reliable or latched endpoint would not match them all.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from shaped_control.bag.writer import OfferedQos

__all__ = ["recording_qos", "subscription_qos"]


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


def recording_qos(offered: Sequence[OfferedQos], depth: int) -> QoSProfile:
    """The recorder's subscription: ``subscription_qos``, keeping all messages if reliable.

    A reliable keep-last reader overwrites what its executor has not taken yet, silently;
    keep-all instead holds them and lets the reliable protocol slow the publisher, whose
    own depth then bounds the loss (which DDS reports as lost messages).
    """
    qos = subscription_qos(offered, depth)
    if qos.reliability == ReliabilityPolicy.RELIABLE:
        qos.history = HistoryPolicy.KEEP_ALL
    return qos
