"""The layering rule: core/ is plain numpy/scipy; bag/, the reports and the CLI need no rclpy."""

import subprocess
import sys

import pytest

CORE = [
    "controllers", "discrete", "ei_shapers", "errors", "metrics", "parameters", "plant",
    "scenario", "shapers", "simulation", "trajectory",
]  # fmt: skip
NO_RCLPY = ["shaped_control.bag.analysis", "shaped_control.bag.cdr", "shaped_control.bag.reader",
            "shaped_control.bag.writer", "shaped_control.report", "shaped_control.cli",
            "shaped_control.runner", "shaped_control.bag.replay_cli"]


def _loaded_after_import(modules):
    code = (
        "import importlib, sys\n"
        f"for name in {modules!r}: importlib.import_module(name)\n"
        "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return set(done.stdout.split())


def test_core_imports_no_ros_at_all():
    loaded = _loaded_after_import([f"shaped_control.core.{name}" for name in CORE])
    ros = {m for m in loaded if m.startswith(("rclpy", "rosidl", "ament", "rcl", "rmw", "builtin_interfaces"))}
    assert not ros, f"core/ pulled in {sorted(ros)}"


@pytest.mark.parametrize("module", NO_RCLPY)
def test_bag_reports_and_cli_import_without_rclpy(module):
    assert "rclpy" not in _loaded_after_import([module])


def test_every_core_module_is_checked():
    from pathlib import Path

    import shaped_control.core as core

    on_disk = {p.stem for p in Path(core.__file__).parent.glob("*.py")} - {"__init__"}
    assert on_disk == set(CORE)
