"""Shared pieces of the node tests: short scenarios and their offline twin."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import yaml

from shaped_control.config import load_params_file
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import SimResult, simulate

#: How long a test waits for a run or an event before it fails. It bounds a hang, not a
#: speed: a loaded machine is only slower, so it is generous (a test asserts on counts).
WAIT_S = 300.0

#: A short ramp-wait-return (2.6 s plus the shaper), for tests that need no full run.
SHORT_TRAJECTORY = {
    "start_delay_s": 0.1,
    "ramp_s": 0.5,
    "wait_s": 1.0,
    "return_s": 0.5,
    "hold_s": 0.5,
}


def merged_sections(
    params_file: Path | None, values: Mapping[str, Mapping[str, Any]]
) -> dict[str, Any]:
    """A params-file mapping with ``values`` ({node: {name: value}}) laid over it."""
    sections = load_params_file(params_file) if params_file else {}
    for node, given in values.items():
        section = sections.setdefault(node, {}).setdefault("ros__parameters", {})
        section.update(given)
    return sections


def offline(params_file: Path | None, values: Mapping[str, Mapping[str, Any]]) -> SimResult:
    """The core's offline simulation of the same scenario."""
    return simulate(Scenario.from_params(merged_sections(params_file, values)))


class NodeProcess:
    """One node as a process of its own (``python -m shaped_control.nodes.<name>``)."""

    def __init__(self, name: str, params_file: Path, log_dir: Path, *argv: str) -> None:
        self.name = name
        self.log = log_dir / f"{name}.log"
        self._log_file = self.log.open("ab")
        command = [sys.executable, "-m", f"shaped_control.nodes.{name}"]
        self.process = subprocess.Popen(
            [*command, *argv, "--ros-args", "--params-file", str(params_file)],
            stdout=self._log_file,
            stderr=subprocess.STDOUT,
        )

    def stop(self, timeout_s: float = WAIT_S) -> int:
        """SIGINT, then wait; return the exit code."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            return self.process.wait(timeout=timeout_s)
        finally:
            self._log_file.close()

    def output(self) -> str:
        """What the process wrote so far."""
        return self.log.read_text(errors="replace")


def write_params(path: Path, sections: Mapping[str, Mapping[str, Any]]) -> Path:
    """Write ``{node: {name: value}}`` as a ROS 2 params file."""
    data = {node: {"ros__parameters": dict(values)} for node, values in sections.items()}
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def stop_when(done: Callable[[], bool]) -> threading.Event:
    """An Event set once ``done()`` holds (a thread polls it): an end by steps, not wall time."""
    stop = threading.Event()

    def watch() -> None:
        while not stop.is_set() and not done():
            time.sleep(0.01)
        stop.set()

    threading.Thread(target=watch, daemon=True).start()
    return stop


def call(graph: Any, client: Any, request: Any, timeout_s: float = WAIT_S) -> Any:
    """Call a service from a node spun by ``graph``'s executor; return the response.

    A lockstep graph steps on while it waits.
    """
    assert client.wait_for_service(timeout_sec=timeout_s)
    future = client.call_async(request)
    deadline = time.monotonic() + timeout_s
    while not future.done():
        assert time.monotonic() < deadline, "no response from the service"
        graph.spin_once(0.01)
    return future.result()


def commission_plant(plant_params: list[str], options: list[str]) -> dict[str, Any]:
    """``commission --robot OPTIONS --json`` against a ``mujoco_plant`` process: its summary.

    The plant is started with ``-p`` of each of ``plant_params`` and ended after the command;
    the command must succeed, its progress on stderr and the JSON on stdout.
    """
    argv = [sys.executable, "-m", "shaped_control.nodes.mujoco_plant", "--ros-args"]
    for value in plant_params:
        argv += ["-p", value]
    plant = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        done = subprocess.run(
            [sys.executable, "-m", "shaped_control", "commission", "--robot", *options, "--json"],
            capture_output=True, text=True, timeout=1200, check=False,
        )  # fmt: skip
    finally:
        plant.terminate()
        plant.wait(timeout=60)
    assert done.returncode == 0, done.stderr
    assert "[4/4] verification" in done.stderr
    return json.loads(done.stdout)
