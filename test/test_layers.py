"""The layering rule: wire < core < config < bag < nodes < the CLI, and ROS only where needed.

core/ is plain numpy/scipy; the wire contract, the configuration, the bag reading and
analysis, the reports and the CLI need no rclpy. No module imports from a layer above its
own, so there is no import circle between layers.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "shaped_control"
CORE = [
    "compiled_loop", "controllers", "discrete", "ei_shapers", "errors", "freshness", "identify",
    "imu", "metrics", "modes", "parameters",
    "plant",
    "scenario", "shapers", "simulation", "sweep", "trajectory",
    "si_shapers", "recommend", "sensor_cost", "tuning",
]  # fmt: skip
NO_RCLPY = ["shaped_control.wire", "shaped_control.config", "shaped_control.bag.analysis",
            "shaped_control.bag.cdr", "shaped_control.bag.reader", "shaped_control.bag.writer",
            "shaped_control.cli", "shaped_control.nodes.replay_options",
            "shaped_control.nodes.live_options", "shaped_control.bag.identification",
            *(f"shaped_control.commands.{m}" for m in (
                "analyze", "params", "replay", "simulate", "run.command", "paper.command",
                "shaper.command", "recommend.command", "identify.command",
                "commission.command", "tune_pid.command", "modes.command", "sweep.command"))]
#: Layer of each module, lowest first: a module may import only from its layer or below.
LAYERS = {"startup": 0, "wire": 0, "core": 1, "config": 2, "bag": 3, "nodes": 4}  # startup: the
# package itself imports it, so it is at the bottom (standard library only)
APP = 5  # cli, main_job, report, __main__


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
    import shaped_control.core as core

    on_disk = {p.stem for p in Path(core.__file__).parent.glob("*.py")} - {"__init__"}
    assert on_disk == set(CORE)


def _layer(module: str) -> int:
    parts = module.split(".")
    return LAYERS.get(parts[1], APP) if len(parts) > 1 else APP


def _imports(path: Path):
    """Every shaped_control module that ``path`` imports, at module level or inside functions."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("shaped_control"):
            if node.module != "shaped_control":
                yield node.module
                continue
            for alias in node.names:  # a submodule, or a name of the package (__version__)
                is_module = (PACKAGE / alias.name).is_dir() or (PACKAGE / f"{alias.name}.py").is_file()
                yield f"shaped_control.{alias.name}" if is_module else "shaped_control"
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.startswith("shaped_control"))


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        relative = path.relative_to(PACKAGE.parent).with_suffix("")
        yield ".".join(relative.parts).removesuffix(".__init__"), path


def test_no_module_imports_from_a_layer_above_its_own():
    upward = [
        f"{module} (layer {_layer(module)}) imports {target} (layer {_layer(target)})"
        for module, path in _modules()
        for target in _imports(path)
        if target not in ("shaped_control", "shaped_control.__init__") and _layer(target) > _layer(module)
    ]
    assert not upward, "\n".join(upward)


def test_the_layer_rule_sees_an_upward_import(tmp_path):
    # The check itself must be able to fail: a bag module importing nodes is upward.
    fake = tmp_path / "m.py"
    fake.write_text("from shaped_control.nodes.graph import Graph\n")
    assert _layer("shaped_control.bag.m") < max(_layer(t) for t in _imports(fake))
