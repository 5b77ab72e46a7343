"""Every executable, started badly: a Ctrl-C while it starts, no ROS 2 environment.

Each runs as its own process (``python -m ...``, as ``ros2 run`` and the console scripts
do); the answer must be one line and a status (130: interrupted, 2: not set up), never a
traceback, whatever the executable was doing when it happened.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from node_helpers import WAIT_S
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from shaped_control.bag.writer import BagWriter

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
NODES = ("trajectory", "shaper", "controller", "plant", "recorder", "graph", "replay")


def _env(**changes: str | None) -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for name, value in changes.items():
        if value is None:
            env.pop(name, None)
        else:
            env[name] = value
    return env


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    """A small real bag: one /clock message."""
    folder = tmp_path_factory.mktemp("bag") / "clock_bag"
    with BagWriter(folder) as writer:
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for k in range(3):
            message = Clock()
            message.clock.sec = k
            writer.write("/clock", serialize_message(message), k * 1_000_000_000)
    return folder


def _commands(bag: Path, out: Path) -> dict[str, list[str]]:
    commands = {name: ["-m", f"shaped_control.nodes.{name}"] for name in NODES}
    commands["replay"] += [str(bag)]
    commands["shaped-control replay"] = ["-m", "shaped_control", "replay", str(bag)]
    commands["shaped-control run"] = ["-m", "shaped_control", "run", "pid_zv", "--out", str(out)]
    return commands


COMMANDS = (*NODES, "shaped-control replay", "shaped-control run")


def _loaded(pid: int, library: str) -> bool:
    try:
        return library in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.parametrize("name", COMMANDS)
def test_ctrl_c_while_starting_is_one_line_and_130(tmp_path, bag, name):
    command = _commands(bag, tmp_path / "runs")[name]
    process = subprocess.Popen(
        [sys.executable, *command], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        cwd=tmp_path, env=_env(),
    )  # fmt: skip
    deadline = time.monotonic() + WAIT_S
    # numpy loads early in the package's imports, long before rclpy and any node
    while not _loaded(process.pid, "numpy") and process.poll() is None:
        assert time.monotonic() < deadline, "the executable never loaded numpy"
        time.sleep(0.002)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=WAIT_S)
    assert "Traceback" not in err, err
    assert process.returncode == 130, (process.returncode, out, err)
    assert err.strip().splitlines()[-1] == "interrupted", err
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())


@pytest.mark.parametrize(
    "name", ["plant", "graph", "replay", "shaped-control replay", "shaped-control run"]
)
def test_an_rclpy_that_cannot_load_is_one_line(tmp_path, bag, name):
    fake = tmp_path / "fake" / "rclpy"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text(
        'raise ImportError("librcl.so: cannot open shared object file", name="rclpy")\n'
    )
    env = _env(PYTHONPATH=f"{fake.parent}{os.pathsep}{ROOT}")
    done = subprocess.run(
        [sys.executable, *_commands(bag, tmp_path / "runs")[name]], capture_output=True,
        text=True, timeout=WAIT_S, cwd=tmp_path, env=env, check=False,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("error: cannot import rclpy (librcl.so: cannot open")
    assert done.stderr.count("\n") == 1 and "run.sh" in done.stderr


def test_replay_of_an_unfinished_file_warns_in_one_line(tmp_path, bag):
    (mcap,) = bag.glob("*.mcap")
    data = mcap.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) - 40])  # no footer: never finished
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control.nodes.replay", str(cut), "--rate", "100"],
        capture_output=True, text=True, timeout=WAIT_S, cwd=tmp_path, env=_env(), check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (
        done.stderr.startswith(f"warning: {cut} was never finished")
        and done.stderr.count("\n") == 1
    )
    assert done.stdout.startswith("replayed ")
