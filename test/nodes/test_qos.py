"""The bag's plain-data QoS rule becomes the rclpy profile the recorder and replay use."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

from shaped_control.bag.rosbag2 import OfferedQos
from shaped_control.nodes.qos import recording_qos, replay_qos

LATCHED = OfferedQos(reliability="reliable", durability="transient_local")
BEST_EFFORT = OfferedQos(reliability="best_effort", durability="volatile")


def test_replay_publishes_keep_last_with_the_policies_every_publisher_offered():
    qos = replay_qos([LATCHED, LATCHED], 7)
    assert (qos.history, qos.depth) == (HistoryPolicy.KEEP_LAST, 7)
    assert qos.reliability == ReliabilityPolicy.RELIABLE
    assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    mixed = replay_qos([LATCHED, BEST_EFFORT], 7)
    assert (mixed.reliability, mixed.durability) == (
        ReliabilityPolicy.BEST_EFFORT,
        DurabilityPolicy.VOLATILE,
    )


def test_the_recorder_keeps_all_messages_of_reliable_publishers():
    assert recording_qos([LATCHED], 5).history == HistoryPolicy.KEEP_ALL
    assert recording_qos([BEST_EFFORT], 5).history == HistoryPolicy.KEEP_LAST
