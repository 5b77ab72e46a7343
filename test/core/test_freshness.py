"""The freshness rule: the realtime window and the lockstep step gate, example and property."""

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
from shaped_control.core.freshness import RESYNC_AFTER, StepGate, Verdict, Window

MS = 1_000_000
stamps = st.integers(min_value=0, max_value=2**62)
ages = st.integers(min_value=1, max_value=10**12)


@settings(max_examples=500, deadline=None)
@given(stamp=stamps, now=stamps, age=ages, lead=st.integers(min_value=0, max_value=10**12))
def test_window_accepts_exactly_the_stamps_inside_it(stamp, now, age, lead):
    verdict = Window(age, lead).judge(stamp, now)
    inside = now - age <= stamp <= now + lead
    assert (verdict is Verdict.FRESH) == inside
    if not inside:
        assert verdict is (Verdict.STALE if stamp < now - age else Verdict.AHEAD)


@settings(max_examples=300, deadline=None)
@given(kept=stamps, stamp=stamps, now=stamps)
def test_window_admits_only_newer_samples_over_a_fresh_one(kept, stamp, now):
    window = Window(100 * MS, MS)
    verdict = window.admit(stamp, kept, now)
    if verdict is Verdict.FRESH:
        assert window.judge(stamp, now) is Verdict.FRESH
        assert stamp > kept or window.judge(kept, now) is not Verdict.FRESH


def test_a_future_sample_kept_by_mistake_no_longer_blocks_once_out_of_the_window():
    window = Window(100 * MS, MS)
    assert window.admit(5 * MS, kept_ns=10**15, now_ns=5 * MS) is Verdict.FRESH
    assert window.admit(5 * MS, kept_ns=6 * MS, now_ns=6 * MS) is Verdict.STALE


def test_window_and_gate_refuse_invalid_bounds():
    with pytest.raises(ConfigError, match="max_age_ns=0"):
        Window(0, 0)
    with pytest.raises(ConfigError, match="period_ns=0"):
        StepGate(0)


def test_step_gate_takes_the_next_step_and_repeats_only():
    gate = StepGate(MS)
    assert gate.judge(7 * MS) is Verdict.FRESH  # the first step on the grid
    assert gate.judge(7 * MS) is Verdict.REPEAT
    assert gate.judge(8 * MS) is Verdict.FRESH
    assert gate.judge(8 * MS + 1) is Verdict.OFF_STEP
    assert gate.judge(10 * MS) is Verdict.AHEAD
    assert gate.judge(2 * MS) is Verdict.STALE
    assert gate.judge(9 * MS) is Verdict.FRESH  # the stray messages changed nothing
    assert gate.current_ns == 9 * MS


def test_step_gate_follows_a_stream_that_really_moved():
    """A restarted plant re-sends t=0 (or counts from there): the gate follows it."""
    gate = StepGate(MS)
    for k in range(50):
        gate.judge(k * MS)
    verdicts = [gate.judge(0) for _ in range(RESYNC_AFTER)]
    assert verdicts[:-1] == [Verdict.STALE] * (RESYNC_AFTER - 1)
    assert verdicts[-1] is Verdict.RESYNC
    assert gate.judge(MS) is Verdict.FRESH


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
    gate.judge(current * MS)
    for stray in strays:
        assert not gate.judge(max(0, current * MS + stray)).accepted or stray < -current * MS
    assert gate.judge(current * MS + MS) is Verdict.FRESH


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
