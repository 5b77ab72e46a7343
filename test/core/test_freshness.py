"""The freshness rule: the realtime window, the step classifier and the gate, example and property."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shaped_control.core.controllers import (
    SIGNAL_LIMIT,
    PIDController,
    PIDGains,
    SMCController,
    SMCParams,
)
from shaped_control.core.errors import ConfigError
from shaped_control.core.freshness import (
    RESYNC_AFTER,
    StampVerdict,
    StepGate,
    Window,
    classify_step,
)

MS = 1_000_000
stamps = st.integers(min_value=0, max_value=2**62)
ages = st.integers(min_value=1, max_value=10**12)


@settings(max_examples=500, deadline=None)
@given(stamp=stamps, now=stamps, age=ages, lead=st.integers(min_value=0, max_value=10**12))
def test_window_accepts_exactly_the_stamps_inside_it(stamp, now, age, lead):
    verdict = Window(age, lead).judge(stamp, now)
    inside = now - age <= stamp <= now + lead
    assert (verdict is StampVerdict.FRESH) == inside
    if not inside:
        assert verdict is (StampVerdict.STALE if stamp < now - age else StampVerdict.AHEAD)


@settings(max_examples=300, deadline=None)
@given(kept=stamps, stamp=stamps, now=stamps)
def test_window_admits_only_newer_samples_over_a_fresh_one(kept, stamp, now):
    window = Window(100 * MS, MS)
    verdict = window.admit(stamp, kept, now)
    if verdict is StampVerdict.FRESH:
        assert window.judge(stamp, now) is StampVerdict.FRESH
        assert stamp > kept or window.judge(kept, now) is not StampVerdict.FRESH


def test_a_future_sample_kept_by_mistake_no_longer_blocks_once_out_of_the_window():
    window = Window(100 * MS, MS)
    assert window.admit(5 * MS, kept_ns=10**15, now_ns=5 * MS) is StampVerdict.FRESH
    assert window.admit(5 * MS, kept_ns=6 * MS, now_ns=6 * MS) is StampVerdict.STALE


def test_window_and_gate_refuse_invalid_bounds():
    with pytest.raises(ConfigError, match="max_age_ns=0"):
        Window(0, 0)
    with pytest.raises(ConfigError, match="period_ns=0"):
        StepGate(0)


@pytest.mark.parametrize(
    ("stamp", "current", "verdict"),
    [
        (0, None, StampVerdict.FRESH),  # no current step: before step 0, so 0 is the next
        (7 * MS, None, StampVerdict.AHEAD),  # a stray before the run starts
        (-3 * MS, None, StampVerdict.STALE),
        (7 * MS + 1, None, StampVerdict.OFF_STEP),
        (8 * MS, 7 * MS, StampVerdict.FRESH),  # the next step
        (7 * MS, 7 * MS, StampVerdict.REPEAT),  # the current step again
        (9 * MS, 7 * MS, StampVerdict.AHEAD),  # two steps ahead
        (6 * MS, 7 * MS, StampVerdict.STALE),
        (8 * MS - 1, 7 * MS, StampVerdict.OFF_STEP),  # off the grid beats every other verdict
        (0, -1, StampVerdict.AHEAD),  # -1 (the controller's "none answered"): no repeat
        (-MS, -1, StampVerdict.STALE),
    ],
)
def test_classify_step_places_a_stamp_against_the_current_step(stamp, current, verdict):
    assert classify_step(stamp, current, MS) is verdict


@settings(max_examples=500, deadline=None)
@given(
    period=st.integers(min_value=1, max_value=10**9),
    k=st.integers(min_value=-(10**6), max_value=10**6),
    offset=st.integers(min_value=-(10**9), max_value=10**9),
    current=st.none() | st.integers(min_value=-(10**6), max_value=10**6),
)
def test_classify_step_agrees_with_step_indices(period, k, offset, current):
    """On the grid the verdict is the step difference: 0 repeat, 1 next, > 1 ahead, < 0 stale."""
    stamp = k * period + offset
    verdict = classify_step(stamp, None if current is None else current * period, period)
    if offset % period:
        assert verdict is StampVerdict.OFF_STEP
        return
    steps = stamp // period - (-1 if current is None else current)  # None: before step 0
    expected = {0: StampVerdict.REPEAT, 1: StampVerdict.FRESH}.get(steps)
    assert verdict is (expected or (StampVerdict.AHEAD if steps > 1 else StampVerdict.STALE))


@settings(max_examples=300, deadline=None)
@given(stamps=st.lists(st.integers(min_value=0, max_value=20).map(lambda k: k * MS), max_size=30))
def test_the_gate_says_what_the_classifier_says_until_it_resynchronises(stamps):
    """The gate adds only memory: the current step it keeps, and RESYNC after a refused run."""
    gate = StepGate(MS)
    for stamp in stamps:
        before = gate.current_ns
        verdict = gate.judge(stamp)
        if verdict is not StampVerdict.RESYNC:
            assert verdict is classify_step(stamp, before, MS)
        assert gate.current_ns == (
            stamp if verdict in (StampVerdict.FRESH, StampVerdict.RESYNC) else before
        )


def test_step_gate_takes_the_next_step_and_repeats_only():
    gate = StepGate(MS)
    for k in range(7):
        assert gate.judge(k * MS) is StampVerdict.FRESH  # from step 0, one at a time
    assert gate.judge(7 * MS) is StampVerdict.FRESH
    assert gate.judge(7 * MS) is StampVerdict.REPEAT
    assert gate.judge(8 * MS) is StampVerdict.FRESH
    assert gate.judge(8 * MS + 1) is StampVerdict.OFF_STEP
    assert gate.judge(10 * MS) is StampVerdict.AHEAD
    assert gate.judge(2 * MS) is StampVerdict.STALE
    assert gate.judge(9 * MS) is StampVerdict.FRESH  # the stray messages changed nothing
    assert gate.current_ns == 9 * MS


def test_step_gate_follows_a_stream_that_really_moved():
    """A restarted plant re-sends t=0 (or counts from there): the gate follows it."""
    gate = StepGate(MS)
    for k in range(50):
        gate.judge(k * MS)
    verdicts = [gate.judge(0) for _ in range(RESYNC_AFTER)]
    assert verdicts[:-1] == [StampVerdict.STALE] * (RESYNC_AFTER - 1)
    assert verdicts[-1] is StampVerdict.RESYNC
    assert gate.judge(MS) is StampVerdict.FRESH


@settings(max_examples=300, deadline=None)
@given(
    current=st.integers(min_value=0, max_value=10**9),
    strays=st.lists(
        st.integers(min_value=-(10**12), max_value=10**12).filter(lambda d: d not in (0, MS)),
        max_size=RESYNC_AFTER - 1,
    ),
)
def test_fewer_stray_stamps_than_the_resync_count_never_move_the_gate(current, strays):
    gate = StepGate(MS)
    gate.current_ns = current * MS  # a run at step ``current``
    for stray in strays:
        assert not gate.judge(max(0, current * MS + stray)).accepted or stray < -current * MS
    assert gate.judge(current * MS + MS) is StampVerdict.FRESH


@settings(max_examples=300, deadline=None)
@given(
    strays=st.lists(
        st.integers(min_value=-(10**12), max_value=10**12).filter(lambda d: d != 0),
        max_size=RESYNC_AFTER - 1,
    )
)
def test_stray_stamps_before_step_0_are_refused_and_the_run_starts_at_once(strays):
    """Issue 21: a stray /clock or raw reference before the run was taken as its first step,
    and the start stalled until the real stream re-synchronised the gate (about 4 s)."""
    gate = StepGate(MS)
    assert [gate.judge(stray).accepted for stray in strays] == [False] * len(strays)
    assert gate.current_ns is None
    assert [gate.judge(k * MS) for k in range(3)] == [StampVerdict.FRESH] * 3


def test_a_node_that_joins_a_running_loop_follows_it_once_it_persists():
    """A node started mid-run sees step k re-sent (or a history from k): taken as a stream."""
    gate = StepGate(MS)
    verdicts = [gate.judge(500 * MS) for _ in range(RESYNC_AFTER)]
    assert verdicts == [StampVerdict.AHEAD] * (RESYNC_AFTER - 1) + [StampVerdict.RESYNC]
    assert gate.judge(501 * MS) is StampVerdict.FRESH


HOSTILE = [np.nan, np.inf, -np.inf, 1.7e308, -1.7e308, 2 * SIGNAL_LIMIT]


@pytest.mark.parametrize("bad", HOSTILE)
def test_pid_state_survives_a_hostile_sample(bad):
    """The tester saw v1 = 1.7e308 make the derivative NaN and the PID output 0 N for ever."""
    gains = PIDGains(kp=100.0, ki=20.0, kd=30.0, derivative_filter_s=0.01, umax_n=75.0)
    hit, clean = PIDController(gains, 0.001), PIDController(gains, 0.001)
    reference = np.array([1.0, 0.0, 0.0])
    for k in range(5):
        measured = np.array([0.01 * k, 0.1])
        hit.step(reference, measured)
        clean.step(reference, measured)
    assert hit.step(reference, np.array([0.0, bad])) == 0.0  # refused: no effort
    for k in range(5, 10):
        measured = np.array([0.01 * k, 0.1])
        assert hit.step(reference, measured) == clean.step(reference, measured)


@pytest.mark.parametrize("bad", HOSTILE)
def test_smc_gives_zero_effort_on_a_hostile_sample(bad):
    smc = SMCController(SMCParams(), 0.001)
    assert smc.step(np.array([1.0, 0.0, bad]), np.array([0.0, 0.0])) == 0.0
    assert abs(smc.step(np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0]))) > 0.0
