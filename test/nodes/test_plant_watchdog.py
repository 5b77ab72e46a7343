"""The lockstep watchdog: at least one control period, and a log that stays short.

A ``step_timeout_s`` below the control period would call every step late; it is refused
like every other bad value (one line naming it, exit status 2). A plant that waits long
logs its time-outs at the 1st, 2nd, 4th, ... one: counted on watchdog ticks, not on time.
"""

from __future__ import annotations

import re
import subprocess
import sys
import types
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context

from shaped_control.core.errors import ConfigError
from shaped_control.core.scenario import Scenario
from shaped_control.nodes import plant as plant_module
from shaped_control.nodes.plant import PlantNode

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("values", "message"),
    [
        (
            {"step_timeout_s": 1e-9},
            "plant.step_timeout_s=1e-09 is out of range: expected step_timeout_s >= 1e-06",
        ),
        (
            {"step_timeout_s": 0.0005},
            "plant.step_timeout_s=0.0005 is out of range: expected step_timeout_s >= "
            "control_period_s (0.001 s, one control period)",
        ),
        (
            {"step_timeout_s": 0.005, "control_period_s": 0.01},
            "expected step_timeout_s >= control_period_s (0.01 s",
        ),
    ],
)
def test_a_step_timeout_below_one_control_period_is_refused(values, message):
    sections = {
        "/**": {"ros__parameters": {"control_period_s": values.pop("control_period_s", 0.001)}}
    }
    sections["plant"] = {"ros__parameters": values}
    with pytest.raises(ConfigError, match=re.escape(message)):
        Scenario.from_params(sections)


def test_the_plant_executable_refuses_it_in_one_line():
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control.nodes.plant", "--ros-args", "-p", "step_timeout_s:=1e-9"],
        capture_output=True, text=True, timeout=60, check=False, cwd=ROOT,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "plant.step_timeout_s=1e-09 is out of range" in lines[0], done.stderr


class _Clock:
    """time.monotonic for the plant module: a step_timeout_s further at every reading."""

    def __init__(self, step_s: float) -> None:
        self.now, self.step_s = 0.0, step_s

    def monotonic(self) -> float:
        self.now += self.step_s
        return self.now


class _Logger:
    def __init__(self) -> None:
        self.warnings: list[str] = []

    def warn(self, message: str) -> None:
        self.warnings.append(message)

    info = warning = warn


def test_the_watchdog_warning_is_logged_at_powers_of_two(monkeypatch):
    context = Context()
    rclpy.init(args=["test", "--ros-args", "-p", "step_timeout_s:=0.001"], context=context)
    try:
        node = PlantNode(context=context, autostart=False)
        logger = _Logger()
        monkeypatch.setattr(node, "get_logger", lambda: logger)
        monkeypatch.setattr(
            plant_module, "time", types.SimpleNamespace(monotonic=_Clock(0.01).monotonic)
        )
        node.start()  # nobody answers: every tick finds the effort late
        for _ in range(200):
            node._on_watchdog()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert node.step_timeouts == 200
    assert len(logger.warnings) == 8, logger.warnings  # 1, 2, 4, ..., 128
    assert "(128 time-outs so far; logged at powers of two)" in logger.warnings[-1]
