"""One QoS rule meets the original publishers, for the recorder and for replay."""

from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from shaped_control.bag.qos import subscription_qos
from shaped_control.bag.writer import OfferedQos

RELIABLE = OfferedQos(reliability="reliable", durability="volatile")
LATCHED = OfferedQos(reliability="reliable", durability="transient_local")
BEST_EFFORT = OfferedQos(reliability="best_effort", durability="volatile")


def test_reliable_and_latched_only_if_every_publisher_is():
    qos = subscription_qos([LATCHED, LATCHED], 7)
    assert qos.depth == 7
    assert qos.reliability == ReliabilityPolicy.RELIABLE
    assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    mixed = subscription_qos([LATCHED, RELIABLE, BEST_EFFORT], 7)
    assert mixed.reliability == ReliabilityPolicy.BEST_EFFORT
    assert mixed.durability == DurabilityPolicy.VOLATILE


def test_no_known_publisher_is_reliable_and_volatile():
    qos = subscription_qos([], 10)
    assert qos.reliability == ReliabilityPolicy.RELIABLE
    assert qos.durability == DurabilityPolicy.VOLATILE
