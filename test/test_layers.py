"""The layering rule: wire < core < config < bag < nodes < commands < the CLI, ROS only where needed.

core/ is plain numpy/scipy; every module outside nodes/ imports without rclpy. No module imports from a layer above its own, the import
graph (module level and inside functions) has no circle, and no module imports a
command's ``command`` module: the CLI loads those from its table, and a command may use
another command's computation, report or figures only.
"""

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "shaped_control"
CORE = [
    "compiled_loop", "controllers", "discrete", "ei_shapers", "errors", "freshness", "identify",
    "imu", "lateness", "metrics", "chunked_metrics", "modes", "parameters", "jtc_interpolation",
    "joint_shapers",
    "trajectory_shaping",
    "plant",
    "scenario", "shapers", "simulation", "sweep", "trajectory",
    "si_shapers", "recommend", "sensor_cost", "tuning", "excitation", "formatting",
]  # fmt: skip
#: Modules of nodes/ that must import without rclpy: the CLI builds their options.
ROS_FREE_NODES = [
    "shaped_control.nodes.live_options",
    "shaped_control.nodes.entry",  # --help without ROS
    "shaped_control.nodes.help_texts",
]
#: Layer of each room, lowest first: a module may import only from its layer or below.
LAYERS = {
    "startup": 0, "wire": 0, "core": 1, "config": 2, "bag": 3, "physics": 3, "nodes": 4,
    "commands": 5,
}  # fmt: skip
# startup: the package itself imports it, so it is at the bottom (standard library only);
# physics/ (MuJoCo, no ROS) reads bags of joint states, so it sits beside bag/
APP = 6  # cli, __main__
ROS = ("rclpy", "rosidl", "ament", "rcl", "rmw", "builtin_interfaces")


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        relative = path.relative_to(PACKAGE.parent).with_suffix("")
        yield ".".join(relative.parts).removesuffix(".__init__"), path


def _no_rclpy():
    """Every module that must import without rclpy: all outside nodes/."""
    outside = [m for m, _ in _modules() if not m.startswith("shaped_control.nodes")]
    return [m for m in outside if m != "shaped_control.__main__"]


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
    ros = {m for m in loaded if m.startswith(ROS)}
    assert not ros, f"core/ pulled in {sorted(ros)}"


def test_every_module_outside_nodes_imports_without_rclpy():
    modules = _no_rclpy() + ROS_FREE_NODES
    assert len(modules) > 60  # derived from the tree: a new module is checked unasked
    if "rclpy" in _loaded_after_import(modules):  # one interpreter for all; then who
        guilty = [m for m in modules if "rclpy" in _loaded_after_import([m])]
        raise AssertionError(f"these import rclpy: {guilty}")


def test_the_ros_free_list_is_complete_and_its_exceptions_exist():
    names = {m for m, _ in _modules()}
    assert set(ROS_FREE_NODES) <= names
    outside = {m for m in names if not m.startswith("shaped_control.nodes")}
    assert outside - set(_no_rclpy()) == {"shaped_control.__main__"}


def test_the_ros_free_check_sees_a_module_that_imports_rclpy():
    assert "rclpy" in _loaded_after_import(["shaped_control.nodes.replay"])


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
        if (
            isinstance(node, ast.ImportFrom)
            and node.module
            and node.module.startswith("shaped_control")
        ):
            if node.module != "shaped_control":
                base = node.module
                for alias in node.names:  # a submodule (from a.b import c) or a name of a.b
                    sub = PACKAGE.parent / Path(*base.split("."), alias.name)
                    is_module = sub.is_dir() or sub.with_suffix(".py").is_file()
                    yield f"{base}.{alias.name}" if is_module else base
                continue
            for alias in node.names:  # a submodule, or a name of the package (__version__)
                is_module = (PACKAGE / alias.name).is_dir() or (
                    PACKAGE / f"{alias.name}.py"
                ).is_file()
                yield f"shaped_control.{alias.name}" if is_module else "shaped_control"
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.startswith("shaped_control"))


def _graph():
    return {module: set(_imports(path)) - {module, "shaped_control"} for module, path in _modules()}


def _upward(graph):
    return [
        f"{module} (layer {_layer(module)}) imports {target} (layer {_layer(target)})"
        for module, targets in graph.items()
        for target in sorted(targets)
        if _layer(target) > _layer(module)
    ]


def test_no_module_imports_from_a_layer_above_its_own():
    assert not _upward(_graph()), "\n".join(_upward(_graph()))


def test_the_layer_rule_sees_an_upward_import(tmp_path):
    # The check itself must be able to fail: a bag module importing nodes is upward.
    fake = tmp_path / "m.py"
    fake.write_text("from shaped_control.nodes.graph import Graph\n")
    assert _upward({"shaped_control.bag.m": set(_imports(fake))})
    assert _upward({"shaped_control.nodes.m": {"shaped_control.commands.run.compute"}})


def _circles(graph):
    """Every import circle of ``graph`` (module -> modules it imports), each as a path."""
    found, done, stack = [], set(), []

    def visit(module):
        if module in stack:
            found.append([*stack[stack.index(module) :], module])
            return
        if module in done:
            return
        stack.append(module)
        for target in sorted(graph.get(module, ())):
            visit(target)
        stack.pop()
        done.add(module)

    for module in sorted(graph):
        visit(module)
    return found


def test_the_import_graph_has_no_circle():
    circles = _circles(_graph())
    assert not circles, "\n".join(" -> ".join(c) for c in circles)


def test_the_circle_check_sees_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _circles(graph) == [["a", "b", "c", "a"]]


def _is_command_module(module: str) -> bool:
    """A command's ``command`` module: ``commands/<name>.py`` or ``commands/<name>/command.py``."""
    parts = module.split(".")
    if parts[:2] != ["shaped_control", "commands"] or len(parts) < 3 or parts[2] == "_shared":
        return False
    return (len(parts) == 3 and not (PACKAGE / "commands" / parts[2]).is_dir()) or parts[3:] == [
        "command"
    ]


def _command_rule(graph):
    return [
        f"{module} imports the command module {target}"
        for module, targets in graph.items()
        for target in sorted(targets)
        if _is_command_module(target) and target != module
    ]


def test_no_module_imports_a_command_module():
    # The CLI reads its table and imports the one command asked for, by name.
    assert not _command_rule(_graph()), "\n".join(_command_rule(_graph()))


def test_the_command_rule_sees_a_command_that_imports_another():
    assert _is_command_module("shaped_control.commands.simulate")
    assert _is_command_module("shaped_control.commands.identify.command")
    assert not _is_command_module("shaped_control.commands.identify.compute")
    assert not _is_command_module("shaped_control.commands._shared.options")
    graph = {
        "shaped_control.commands.commission.compute": {"shaped_control.commands.identify.command"}
    }
    assert _command_rule(graph)


def test_every_command_of_the_cli_table_is_a_command_module():
    from shaped_control.cli import COMMANDS

    assert all(_is_command_module(command.module) for command in COMMANDS)
    on_disk = {m for m, _ in _modules() if _is_command_module(m)}
    assert on_disk == {command.module for command in COMMANDS}
