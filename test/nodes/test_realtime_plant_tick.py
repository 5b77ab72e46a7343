"""The realtime plant's tick: stamped with its scheduled time, skipped periods integrated and counted.

The node's clock and its timer's schedule are stand-ins, so the test counts ticks and
periods and never depends on the machine's timing.
"""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
import rclpy
from rclpy.context import Context

from shaped_control.nodes.plant import PlantNode

pytestmark = pytest.mark.ros

PERIOD_NS = 1_000_000
T0_NS = 1_700_000_000 * 10**9  # a wall-clock time on the grid


class _Schedule:
    """The node's clock and its tick timer: each tick comes ``late_ns`` after its slot."""

    def __init__(self) -> None:
        self.now_ns = 0

    def at(self, slot: int, late_ns: int) -> None:
        self.now_ns = T0_NS + slot * PERIOD_NS + late_ns

    def now(self) -> types.SimpleNamespace:
        return types.SimpleNamespace(nanoseconds=self.now_ns)

    def time_until_next_call(self) -> int:  # the timer was called: its next slot
        return T0_NS + (self.now_ns - T0_NS) // PERIOD_NS * PERIOD_NS + PERIOD_NS - self.now_ns


@pytest.fixture
def plant(monkeypatch):
    context = Context()
    rclpy.init(
        args=["test", "--ros-args", "-p", "mode:=realtime", "-p", "control_period_s:=0.001"],
        context=context,
    )
    try:
        node = PlantNode(context=context, record_history=True)
        schedule = _Schedule()
        monkeypatch.setattr(node, "get_clock", lambda: schedule)
        node._tick_timer = schedule
        yield node, schedule
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_a_late_tick_is_stamped_with_its_slot_and_the_skipped_periods_are_integrated(plant):
    node, schedule = plant
    initial = node.state
    for slot, late_ns in [(0, 30_000), (1, 900_000), (2, 10_000), (5, 400_000), (6, 999_000)]:
        schedule.at(slot, late_ns)
        node._on_tick()
    stamps = [int(row[0]) for row in node.history]
    assert stamps == [T0_NS + slot * PERIOD_NS for slot in (0, 1, 2, 5, 6)]
    assert node.skipped_periods == 2  # slots 3 and 4 had no tick
    assert node.step_index == 7  # the physics went on through them
    expected = initial
    for _ in range(7):  # no effort came: zero force throughout
        expected = node.model.step_one(expected, 0.0)
    assert node.state == expected


def test_a_gap_beyond_the_step_timeout_is_a_jump_not_integrated(plant):
    node, schedule = plant
    schedule.at(0, 0)
    node._on_tick()
    gap = round(node.parameters.values["step_timeout_s"] * 1e9) // PERIOD_NS + 5
    schedule.at(gap, 0)
    node._on_tick()
    assert node.step_index == 2 and node.skipped_periods == 0
    assert int(node.history[-1][0]) == T0_NS + gap * PERIOD_NS


def test_the_stamp_is_never_ahead_of_the_clock_nor_repeated(plant):
    node, schedule = plant
    schedule.at(0, 0)
    node._on_tick()
    schedule.at(1, 500_000)
    schedule.time_until_next_call = lambda: 2 * PERIOD_NS  # a timer event queued early
    node._on_tick()
    schedule.at(1, 700_000)  # another one, still within slot 1
    node._on_tick()
    stamps = [int(row[0]) for row in node.history]
    assert stamps == [T0_NS, T0_NS + PERIOD_NS]  # slot 1 once, not slot 2 ahead of time
    assert node.step_index == 2 and node.skipped_periods == 0


def test_the_diagnostics_carry_the_lateness_of_each_state_s_first_effort(plant, monkeypatch):
    from shaped_control.nodes import diagnostics, messages

    node, schedule = plant
    published: list[dict] = []
    monkeypatch.setattr(
        diagnostics, "publish", lambda _n, _p, _l, _m, values, **_: published.append(values)
    )
    effort = messages.EffortWriter()
    # (the tick's slot, its state's answer at + µs): slot 2's comes after slot 3's tick
    for slot, late_us in ((0, 210), (1, 340), (2, 1_600)):
        schedule.at(slot, 20_000)
        node._on_tick()
        if late_us > 1_000:
            schedule.at(slot + 1, 20_000)
            node._on_tick()
        schedule.now_ns = T0_NS + slot * PERIOD_NS + late_us * 1000
        for _ in range(2):  # the answer and its repeat (the controller's timer)
            node._on_effort(effort.fill(T0_NS + slot * PERIOD_NS, 1.0))
        node._on_effort(effort.fill(schedule.now_ns - 7, 0.0))  # a time-out's: no state's
    node.publish_diagnostics()
    node.publish_diagnostics()  # nothing since: no values
    values = published[0]
    assert values["lateness_efforts"] == 3
    assert values["lateness_max_us"] == 1_600
    assert values["lateness_p50_us"] == 340
    assert values["lateness_p99_us"] == pytest.approx(float(np.percentile([210, 340, 1600], 99)))
    assert published[1]["lateness_efforts"] == 0 and math.isnan(published[1]["lateness_p99_us"])
