"""One QoS rule meets the original publishers, for the recorder and for replay; plain data."""

from shaped_control.bag.rosbag2 import EndpointQos, OfferedQos, matching_qos

RELIABLE = OfferedQos(reliability="reliable", durability="volatile")
LATCHED = OfferedQos(reliability="reliable", durability="transient_local")
BEST_EFFORT = OfferedQos(reliability="best_effort", durability="volatile")


def test_reliable_and_latched_only_if_every_publisher_is():
    assert matching_qos([LATCHED, LATCHED], 7) == EndpointQos(
        "keep_last", 7, "reliable", "transient_local"
    )
    mixed = matching_qos([LATCHED, RELIABLE, BEST_EFFORT], 7)
    assert (mixed.reliability, mixed.durability) == ("best_effort", "volatile")


def test_no_known_publisher_is_reliable_and_volatile():
    qos = matching_qos([], 10)
    assert (qos.reliability, qos.durability) == ("reliable", "volatile")


def test_the_recorder_keeps_all_only_of_reliable_publishers():
    assert matching_qos([RELIABLE], 5, keep_all_if_reliable=True).history == "keep_all"
    assert matching_qos([BEST_EFFORT], 5, keep_all_if_reliable=True).history == "keep_last"
