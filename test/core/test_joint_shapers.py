"""core/joint_shapers: a shaper per joint, its parameter rows and the streaming bank."""

from __future__ import annotations

import numpy as np
import pytest

from shaped_control.core.discrete import shape_signal
from shaped_control.core.errors import ConfigError
from shaped_control.core.freshness import StampVerdict
from shaped_control.core.joint_shapers import (
    JOINT_ROWS,
    SetpointStream,
    StreamBank,
    design_joint_shapers,
    joint_rows,
    require_axes,
    require_joints,
)
from shaped_control.core.parameters import node_parameters


def values(**designs: dict) -> dict[str, object]:
    out: dict[str, object] = {}
    for joint, design in designs.items():
        out.update({spec.name: spec.default for spec in joint_rows(joint)})
        out.update({f"{joint}.{name}": value for name, value in design.items()})
    return out


def test_each_joint_has_the_graph_shapers_rows_under_its_name():
    graph = [spec.name for spec in node_parameters("shaper") if not spec.shared]
    assert [spec.name for spec in JOINT_ROWS] == graph
    assert [spec.name for spec in joint_rows("elbow")] == [f"elbow.{name}" for name in graph]
    with pytest.raises(ConfigError, match=r"command_shaper.elbow.zeta=1.5 is out of range"):
        joint_rows("elbow")[graph.index("zeta")].coerce(1.5)


@pytest.mark.parametrize(
    ("joints", "message"),
    [
        ([], r"joints=\[\] has 0 names: expected 1 to 64"),
        (["a", "b", "a"], r"joints\[2\]='a' repeats command_shaper.joints\[0\]"),
        (["a", "b c"], r"joints\[1\]='b c' is not a usable joint name"),
        (["a", "linear.w"], r"joints\[1\]='linear.w' is not a usable joint name"),
    ],
)
def test_bad_joint_lists_are_refused(joints, message):
    with pytest.raises(ConfigError, match=message):
        require_joints(joints)


def test_a_twist_takes_its_axes_only():
    require_axes(require_joints(["linear.x", "angular.z"]))
    with pytest.raises(ConfigError, match=r"joints\[1\]='wheel' is not an axis of a twist"):
        require_axes(require_joints(["linear.x", "wheel"]))


def test_a_bad_joint_design_names_the_joint():
    with pytest.raises(ConfigError, match=r"joint wrist: .*dt_s=0.1 is too coarse"):
        design_joint_shapers(
            values(elbow={"type": "zv"}, wrist={"type": "zv", "wn_rad_s": 40.0}),
            ("elbow", "wrist"),
            0.1,
        )


def test_the_bank_streams_each_joint_as_its_shaper_does_offline():
    joints = ("a", "b", "c")
    shapers = design_joint_shapers(
        values(
            a={"type": "zvd", "wn_rad_s": 8.0},
            b={"type": "none"},
            c={"type": "ei", "wn_rad_s": 15.0, "zeta": 0.01},
        ),
        joints,
        0.005,
    )
    signal = np.random.default_rng(0).normal(size=(400, 3)).cumsum(axis=0)
    bank = StreamBank(shapers)
    streamed = np.array([bank.step(row.tolist()) for row in signal])
    for column, shaper in enumerate(shapers):
        np.testing.assert_array_equal(streamed[:, column], shape_signal(shaper, signal[:, column]))
    with pytest.raises(ConfigError, match="a sample of 2 values is invalid: expected 3"):
        bank.step([0.0, 1.0])


def test_a_retarget_switches_without_a_jump_and_only_the_joints_that_changed():
    joints = ("a", "b")
    first = design_joint_shapers(
        values(a={"type": "zv", "wn_rad_s": 8.0}, b={"type": "zv", "wn_rad_s": 8.0}), joints, 0.005
    )
    second = design_joint_shapers(
        values(a={"type": "zv", "wn_rad_s": 8.0}, b={"type": "zvd", "wn_rad_s": 5.0}), joints, 0.005
    )
    bank = StreamBank(first)
    ramp = np.linspace(0.0, 1.0, 200)
    out = [bank.step([x, x]) for x in ramp[:100]]
    bank.retarget(second)
    assert bank.switching
    out += [bank.step([x, x]) for x in ramp[100:]]
    out = np.array(out)
    assert np.abs(np.diff(out, axis=0)).max() < 2 * (ramp[1] - ramp[0])  # no jump at the switch
    np.testing.assert_array_equal(out[:, 0], shape_signal(first[0], ramp))  # a did not change


def stream(hold: bool = True) -> SetpointStream:
    shapers = design_joint_shapers(
        values(a={"type": "zv", "wn_rad_s": 8.0}, b={"type": "none"}), ("a", "b"), 0.01
    )
    return SetpointStream(shapers, 10_000_000, 50_000_000, hold=hold)


def test_a_stream_holds_setpoints_over_gaps_and_rate_changes_on_its_grid():
    s = stream()
    assert s.tick(0) is None  # nothing offered yet
    assert s.offer([1.0, 2.0], None, 0) is StampVerdict.FRESH
    assert s.tick(0) == pytest.approx([1.0, 2.0])  # the first sample fills the history
    assert s.tick(5_000_000) is None  # half a period: nothing to shape
    s.offer([3.0, 4.0], None, 10_000_000)
    out = s.tick(30_000_000)  # three periods passed, two with no tick: shaped all the same
    assert s.periods == 3 and s.missed == 2 and out[1] == 4.0
    for k in range(4, 60):  # faster setpoints than periods: the latest one wins
        s.offer([3.0, 4.0 + k], None, k * 10_000_000 - 1)
        s.offer([3.0, 5.0 + k], None, k * 10_000_000)
        assert s.tick(k * 10_000_000)[1] == 5.0 + k


def test_a_timer_paced_stream_counts_a_jittered_tick_as_one_period():
    s = stream()
    s.offer([0.0, 0.0], None, 0)
    s.tick(0, timer=True)
    for k, jitter in enumerate([-2_000_000, 3_000_000, -4_000_000, 0], start=1):
        assert s.tick(k * 10_000_000 + jitter, timer=True) is not None
    assert s.periods == 4 and s.missed == 0
    s.tick(6 * 10_000_000 + 1_000_000, timer=True)  # a period late: one missed
    assert s.periods == 6 and s.missed == 1


def test_stamped_setpoints_follow_the_freshness_rule_and_stale_velocities_stop():
    s = stream(hold=False)
    assert s.offer([1.0, 1.0], 100_000_000, 100_000_000) is StampVerdict.FRESH
    assert s.offer([2.0, 2.0], 90_000_000, 100_000_000) is StampVerdict.STALE  # older than the held
    assert s.offer([2.0, 2.0], 200_000_000, 100_000_000) is StampVerdict.AHEAD  # beyond a period
    assert s.offer([2.0, 2.0], 10_000_000, 100_000_000) is StampVerdict.STALE  # older than timeout
    s.tick(100_000_000)
    outputs = [s.tick(100_000_000 + k * 10_000_000) for k in range(1, 80)]
    assert s.stale and s.stale_events == 1
    assert outputs[-1] == [0.0, 0.0]  # a stale velocity becomes 0, shaped down to it
    held = stream(hold=True)
    held.offer([1.0, 1.0], 0, 0)
    held.tick(0)
    assert [held.tick(k * 10_000_000) for k in range(1, 40)][-1] == pytest.approx([1.0, 1.0])
