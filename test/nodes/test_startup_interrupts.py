"""A Ctrl-C at any moment of start-up ends the executable promptly, in one line.

Each executable runs as its own process and gets one SIGINT at a moment of its start:
when the rclpy extension, numpy or scipy has just been mapped (the package's modules are
being imported), and shortly after (the nodes are being built, the first spins). The
outcomes are counted: a Ctrl-C while it starts ends in ``interrupted`` and status 130; one
that lands once it spins ends it as a stop does (a node 0, the graph 130); never a
traceback, never a process that runs on; a bag, if one was begun, is readable.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import pytest

from shaped_control.bag.reader import open_bag

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
#: The libraries whose mapping marks a moment of the imports (in the order they load).
LIBRARIES = ("_rclpy_pybind11", "numpy", "scipy")
#: Moments after scipy is mapped (s): the last imports, the nodes being built.
AFTER_S = (0.2, 0.6)
#: The moment the process has written its first line to stderr (a node is up and spins),
#: and these seconds after it: the first second of spinning.
LOGGED = "its first line"
AFTER_LOG_S = (0.0, 0.7)
#: The executables that write nothing as they start: later moments after scipy instead.
SILENT = {"shaper": (1.2, 2.0), "simulate": ()}
COMMANDS = {
    "controller": ["-m", "shaped_control.nodes.controller"],
    "plant": ["-m", "shaped_control.nodes.plant"],
    "shaper": ["-m", "shaped_control.nodes.shaper"],
    "live": ["-m", "shaped_control.nodes.live", "--port", "0"],
    "graph": ["-m", "shaped_control.nodes.graph", "--keep-running", "--live", "0"],
    "recorder": ["-m", "shaped_control.nodes.recorder", "--ros-args", "-p", "run_name:=bag"],
    "simulate": ["-m", "shaped_control", "simulate"],  # no rclpy: numpy and scipy only
}
#: What a Ctrl-C after start-up may also give: a node stops cleanly with 0, and a
#: simulation may be over before the signal comes.
STOPPED = {"controller": 0, "plant": 0, "shaper": 0, "live": 0, "recorder": 0, "simulate": 0}


def _mapped(pid: int, library: str) -> bool:
    try:
        return library in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


def _wait(process: subprocess.Popen[str], lines: list[str], library: str) -> None:
    """Until ``library`` is mapped (``LOGGED``: the process has written a line to stderr)."""
    deadline = time.monotonic() + 60.0
    while process.poll() is None:
        if lines if library == LOGGED else _mapped(process.pid, library):
            return
        assert time.monotonic() < deadline, f"{process.args} never reached {library}"
        time.sleep(0.001)


def _interrupt(command: list[str], cwd: Path, library: str, after_s: float) -> tuple[int, str]:
    """Start ``command``, SIGINT it at the moment (``_wait``, plus ``after_s``); its end."""
    process = subprocess.Popen(
        [sys.executable, *command], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        text=True, cwd=cwd, env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(process.stderr.readline, "")))
    reader.start()
    try:
        _wait(process, lines, library)
        time.sleep(after_s)
        process.send_signal(signal.SIGINT)
        process.wait(timeout=60)  # generous: a loaded machine
    finally:
        process.kill()
        reader.join(timeout=60)
    return process.returncode, "".join(lines)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_a_ctrl_c_at_any_moment_of_start_up_ends_it_in_one_line(tmp_path, name):
    libraries = LIBRARIES[1:] if name == "simulate" else LIBRARIES
    moments = [(library, 0.0) for library in libraries] + [("scipy", s) for s in AFTER_S]
    if name in SILENT:
        moments += [("scipy", s) for s in SILENT[name]]
    else:
        moments += [(LOGGED, s) for s in AFTER_LOG_S]
    outcomes: Counter[str] = Counter()
    for k, (library, after_s) in enumerate(moments):
        cwd = tmp_path / str(k)
        cwd.mkdir()
        status, err = _interrupt(COMMANDS[name], cwd, library, after_s)
        last = (err.strip().splitlines() or [""])[-1]
        assert "Traceback" not in err, (library, after_s, err)
        if status == 130:
            assert last.startswith("interrupted"), (library, after_s, err)
        else:
            assert status == STOPPED.get(name), (library, after_s, status, err)
        outcomes["interrupted (130)" if status == 130 else f"stopped ({status})"] += 1
        for bag in cwd.glob("runs/*"):  # a recorder that had begun: its bag is readable
            open_bag(bag)
    print(f"\n{name}: {dict(outcomes)}")
    assert sum(outcomes.values()) == len(moments)
    # the moments while it imports always end as interrupted
    assert outcomes["interrupted (130)"] >= len(libraries)
