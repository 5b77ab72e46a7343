"""``--help`` of the executables: at once, without ROS, with an example; and up to date."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from shaped_control.nodes import entry
from shaped_control.nodes.help_texts import HELP

ROOT = Path(__file__).resolve().parents[2]
#: Modules that --help must not load: ROS, and the numerical stack behind the core.
HEAVY = ("rclpy", "numpy", "scipy", "yaml", "shaped_control.core.parameters")


def setup_executables() -> dict[str, str]:
    tree = ast.parse((ROOT / "setup.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and node.targets[0].id == "EXECUTABLES":
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py has no EXECUTABLES")


def test_every_node_executable_starts_through_the_entry_module():
    targets = setup_executables()
    assert targets.pop("shaped-control") == "shaped_control.cli:main"
    assert targets == {name: f"shaped_control.nodes.entry:{name}" for name in entry.MODULES}
    assert set(HELP) == set(entry.MODULES)


@pytest.mark.parametrize("name", ["trajectory", "graph"])
def test_help_loads_nothing_heavy_and_shows_an_example(name):
    code = (
        "import sys\n"
        "from shaped_control.nodes import entry\n"
        f"status = entry.run({name!r}, ['--help'])\n"
        f"heavy = [m for m in {HEAVY!r} if m in sys.modules]\n"
        "print('loaded:', heavy, status, file=sys.stderr)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert done.stderr.strip() == "loaded: [] 0", done.stderr
    assert done.stdout == HELP[name]
    assert f"usage: {name} " in done.stdout and "\nExample:\n  " in done.stdout
    for word in ("RAW_HISTORY_QOS", "StreamingShaper", "retarget", "EventsExecutor"):
        assert word not in done.stdout


def test_each_executable_shows_an_example_and_no_developer_names():
    for name, text in HELP.items():
        assert "\nExample:\n  " in text, name
        assert "RAW_HISTORY_QOS" not in text and "StreamingShaper.retarget" not in text, name


def test_help_asked_before_the_ros_arguments_only():
    assert entry.asks_for_help(["--record", "runs", "-h"])
    assert not entry.asks_for_help(["--ros-args", "-p", "a:=--help"])
    assert not entry.asks_for_help([])


@pytest.mark.ros
def test_the_stored_help_is_what_each_module_prints():
    """Stale text fails here: run ``python scripts/help_texts.py``."""
    code = (
        "import json\n"
        "from shaped_control.nodes.entry import MODULES, render_help\n"
        "print(json.dumps({name: render_help(name) for name in MODULES}))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    rendered = json.loads(done.stdout)
    stale = sorted(name for name in HELP if HELP[name] != rendered[name])
    assert not stale, f"help of {stale} is stale: run python scripts/help_texts.py"
