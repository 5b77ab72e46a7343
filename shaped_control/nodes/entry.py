"""The executables' entry points: ``--help`` at once, without ROS; anything else, the node.

A node executable's module imports rclpy, the message packages and the core (scipy): a
second or more of CPU before a word is printed. Its help does not change between two runs,
so it is kept as text in ``nodes.help_texts`` (written by ``scripts/help_texts.py`` from
the modules' own ``--help``, and checked against it by the tests) and printed from there:
``trajectory --help`` imports nothing of ROS. Without ``-h``/``--help`` the executable's
module is imported and its ``main`` runs, as ``python -m shaped_control.nodes.<name>``.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import sys
from collections.abc import Callable, Sequence

#: Each executable of setup.py (but the shaped-control command) and its module.
MODULES = {
    "recorder": "recorder",
    "replay": "replay",
    "trajectory": "trajectory",
    "shaper": "shaper",
    "controller": "controller",
    "plant": "plant",
    "graph": "graph",
    "live": "live",
    "mujoco_plant": "mujoco_plant",
    "command_shaper": "command_shaper",
}
#: The width the stored help is wrapped to (argparse reads COLUMNS).
HELP_COLUMNS = 100
#: Executables whose ``main`` takes the arguments without the program's name.
_WITHOUT_PROG = frozenset({"replay", "live"})


def asks_for_help(args: Sequence[str]) -> bool:
    """Whether ``args`` (without the program) has ``-h``/``--help`` before ``--ros-args``."""
    own = list(args)[: list(args).index("--ros-args")] if "--ros-args" in args else args
    return any(word in ("-h", "--help") for word in own)


def render_help(name: str) -> str:
    """What ``name --help`` prints, from its module (imports it: rclpy, the core)."""
    module = importlib.import_module(f"shaped_control.nodes.{MODULES[name]}")
    argv = ["--help"] if name in _WITHOUT_PROG else [name, "--help"]
    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(HELP_COLUMNS)
    try:
        with contextlib.redirect_stdout(io.StringIO()) as text:
            module.main(argv)
    finally:
        if saved is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = saved
    return text.getvalue()


def run(name: str, args: Sequence[str] | None = None) -> int:
    """Run the executable ``name`` with ``args`` (default: the command line's); its status."""
    words = list(sys.argv[1:] if args is None else args)
    if asks_for_help(words):
        from shaped_control.nodes.help_texts import HELP  # noqa: PLC0415 (only for --help)

        sys.stdout.write(HELP[name])
        return 0
    module = importlib.import_module(f"shaped_control.nodes.{MODULES[name]}")
    return int(module.main(words if name in _WITHOUT_PROG else [name, *words]))


def _entry(name: str) -> Callable[[], int]:
    def main() -> int:
        return run(name)

    main.__doc__ = f"The ``{name}`` executable."
    return main


recorder = _entry("recorder")
replay = _entry("replay")
trajectory = _entry("trajectory")
shaper = _entry("shaper")
controller = _entry("controller")
plant = _entry("plant")
graph = _entry("graph")
live = _entry("live")
mujoco_plant = _entry("mujoco_plant")
command_shaper = _entry("command_shaper")
