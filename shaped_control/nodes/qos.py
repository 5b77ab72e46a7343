"""QoS profiles: the graph's topics, and the rclpy form of the bag's QoS rule.

The lockstep chain must not lose a sample, so every data topic is reliable with room for
a burst (depth 100). Volatile durability: a late joiner starts from the next sample, so a
recorder subscribes to ``TOPIC_QOS`` before the graph starts (and the graph waits for it);
/reference/raw alone keeps a history, for a restarted shaper (and a late recorder).
The recorder and replay meet recorded or discovered publishers with
``bag.rosbag2.matching_qos`` (plain data), made an rclpy profile here.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from shaped_control import wire
from shaped_control.bag.rosbag2 import EndpointQos, OfferedQos, matching_qos

#: /clock, references, measured state, truth and effort. /clock too is reliable, not the
#: best-effort depth-1 clock QoS of rclcpp's ClockQoS: in lockstep each tick is a step
#: that the trajectory must answer, so a lost tick would stall the loop until the plant's
#: step timeout. rclpy's own time source subscribes best effort, depth 1, which a reliable
#: publisher serves too (so use_sim_time works).
CHAIN_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Raw reference samples the trajectory keeps for a late joiner (10 s at 1 kHz): a shaper
#: restarted mid-run rebuilds its history from them, so its output does not jump.
RAW_HISTORY_DEPTH = 10_000

#: /reference/raw: as CHAIN_QOS, but transient-local with the last RAW_HISTORY_DEPTH
#: samples (a volatile subscriber matches it too, and gets no history).
RAW_HISTORY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=RAW_HISTORY_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: A /clock that nothing steps by (replay's generated one): rclcpp's ClockQoS, the QoS of
#: ``ros2 bag play --clock``: best effort, the latest tick only.
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

#: /diagnostics, as diagnostic_aggregator and rqt_robot_monitor expect it.
DIAGNOSTICS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: The QoS of each topic of the graph (``wire.TOPIC_TYPES``) as a recorder subscribes to
#: it ahead of discovery: volatile, so that it matches any publisher, the raw reference's
#: transient-local one included (whose history a recorder there from the start needs not).
TOPIC_QOS: dict[str, QoSProfile] = {
    topic: DIAGNOSTICS_QOS if topic == wire.DIAGNOSTICS else CHAIN_QOS for topic in wire.TOPIC_TYPES
}


def profile(qos: EndpointQos) -> QoSProfile:
    """The rclpy profile of a plain-data ``qos``."""
    return QoSProfile(
        history=HistoryPolicy.get_from_short_key(qos.history),
        depth=qos.depth,
        reliability=ReliabilityPolicy.get_from_short_key(qos.reliability),
        durability=DurabilityPolicy.get_from_short_key(qos.durability),
    )


def replay_qos(offered: Sequence[OfferedQos], depth: int) -> QoSProfile:
    """A replay publisher's profile: it stands in for the publishers that offered ``offered``."""
    return profile(matching_qos(offered, depth))


def recording_qos(offered: Sequence[OfferedQos], depth: int) -> QoSProfile:
    """The recorder's subscription to publishers that offer ``offered``: keep-all if reliable."""
    return profile(matching_qos(offered, depth, keep_all_if_reliable=True))
