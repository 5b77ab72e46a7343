"""The realtime plant's tick: stamped with its scheduled time, skipped periods integrated and counted.

The node's clock and its timer's schedule are stand-ins, so the test counts ticks and
periods and never depends on the machine's timing.
"""

from __future__ import annotations

import types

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
