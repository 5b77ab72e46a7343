"""QoS profiles of the graph's topics.

The lockstep chain must not lose a sample, so every data topic is reliable with room for
a burst (depth 100). Volatile durability: a late joiner starts from the next sample, so a
recorder subscribes to ``TOPIC_QOS`` before the graph starts (and the graph waits for it).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from shaped_control import wire

#: /clock, references, measured state, truth and effort.
CHAIN_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: /diagnostics, as diagnostic_aggregator and rqt_robot_monitor expect it.
DIAGNOSTICS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: The QoS every topic of the graph (``wire.TOPIC_TYPES``) is published with.
TOPIC_QOS: dict[str, QoSProfile] = {
    topic: DIAGNOSTICS_QOS if topic == wire.DIAGNOSTICS else CHAIN_QOS for topic in wire.TOPIC_TYPES
}
