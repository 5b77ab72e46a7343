"""The loop's lateness: the ring's quantiles against numpy, and which efforts count."""

import math

import numpy as np
import pytest

from shaped_control.core.lateness import KEYS, Lateness

PERIOD_NS = 1_000_000


def test_the_quantiles_are_numpys_over_the_values_since_the_last_summary():
    values = np.random.default_rng(3).integers(50_000, 900_000, size=700)
    lateness = Lateness(1000, PERIOD_NS)
    for value in values:
        lateness.add(int(value))
    np.testing.assert_array_equal(lateness.values_ns(), values)
    summary = lateness.summary_us()
    p50, p99 = np.percentile(values, [50.0, 99.0]) / 1e3
    assert summary["lateness_p50_us"] == pytest.approx(p50, rel=1e-12)
    assert summary["lateness_p99_us"] == pytest.approx(p99, rel=1e-12)
    assert summary["lateness_max_us"] == values.max() / 1e3
    assert summary["lateness_efforts"] == 700
    empty = lateness.summary_us()  # a summary starts anew
    assert list(empty) == list(KEYS) and empty["lateness_efforts"] == 0
    assert all(math.isnan(empty[key]) for key in KEYS[:3])


def test_a_full_ring_keeps_the_newest_values_and_counts_every_one():
    lateness = Lateness(64, PERIOD_NS)
    for first, count in ((0, 10), (10, 150)):  # the second window wraps the ring twice over
        for value in range(first, first + count):
            lateness.add(value * 1000)
        kept = np.arange(first, first + count)[-64:] * 1000
        np.testing.assert_array_equal(lateness.values_ns(), kept)
        summary = lateness.summary_us()
        assert summary["lateness_efforts"] == count
        assert summary["lateness_p99_us"] == pytest.approx(np.percentile(kept, 99.0) / 1e3)
        assert summary["lateness_max_us"] == kept.max() / 1e3


def test_only_the_first_answer_of_a_published_state_counts():
    lateness = Lateness(16, PERIOD_NS)
    t0 = 1_700_000_000 * 10**9
    assert lateness.arrived(t0, t0 + 200_000, t0)  # the answer of the latest state
    assert not lateness.arrived(t0, t0 + 300_000, t0)  # a repeat
    assert not lateness.arrived(t0 + 123_456, t0 + 400_000, t0)  # off the grid: a time-out's
    assert not lateness.arrived(t0 + PERIOD_NS, t0 + 500_000, t0)  # no such state yet
    state = t0 + 3 * PERIOD_NS  # two states later; the answer of the one before comes late
    assert lateness.arrived(t0 + 2 * PERIOD_NS, state + 800_000, state)
    assert not lateness.arrived(t0 + PERIOD_NS, state + 900_000, state)  # older than one counted
    assert lateness.arrived(state, state + 950_000, state)
    back = t0 - 50 * PERIOD_NS  # the states' time went back (a clock jump): counted afresh
    assert lateness.arrived(back, back + 100_000, back)
    np.testing.assert_array_equal(
        lateness.values_ns(), [200_000, PERIOD_NS + 800_000, 950_000, 100_000]
    )


@pytest.mark.parametrize(("capacity", "period_ns"), [(0, PERIOD_NS), (8, 0)])
def test_an_empty_ring_or_period_is_refused(capacity, period_ns):
    with pytest.raises(ValueError, match="must be >= 1"):
        Lateness(capacity, period_ns)
