"""Executables started straight from the venv's bin, with no environment set up.

Without scripts/env.sh an executable sets AMENT_PREFIX_PATH (and the middleware) to the
venv that holds the ROS 2 wheels before rclpy is imported (``startup.set_up_environment``),
so that rcl starts; an environment already set up is left alone.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from shaped_control import startup
from shaped_control.bag.writer import fresh_directory

BIN = Path(sys.executable).parent
#: The executables that start a node, each refusing a parameter it does not declare once
#: rcl has started (the proof that it did: without the environment it never gets there).
NODE_EXECUTABLES = (
    "trajectory", "shaper", "controller", "plant", "recorder", "live", "mujoco_plant",
)  # fmt: skip


def clean_env(tmp_path: Path) -> dict[str, str]:
    """What ``env -i`` leaves, plus the two variables that keep DDS on this machine."""
    return {
        "PATH": "/usr/bin:/bin",
        "HOME": str(tmp_path),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "0"),
    }


def test_the_venv_prefix_is_set_unless_an_environment_is(monkeypatch, tmp_path):
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    monkeypatch.delenv("RMW_IMPLEMENTATION", raising=False)
    assert not startup.set_up_environment(str(tmp_path))  # not an ament prefix: nothing set
    assert "AMENT_PREFIX_PATH" not in os.environ
    (tmp_path / "share" / "ament_index").mkdir(parents=True)
    assert startup.set_up_environment(str(tmp_path))
    assert os.environ["AMENT_PREFIX_PATH"] == str(tmp_path)
    assert os.environ["RMW_IMPLEMENTATION"] == startup.DEFAULT_RMW
    monkeypatch.setenv("AMENT_PREFIX_PATH", "/opt/ros/jazzy")
    assert not startup.set_up_environment(str(tmp_path))
    assert os.environ["AMENT_PREFIX_PATH"] == "/opt/ros/jazzy"


@pytest.mark.ros
def test_graph_runs_from_a_clean_environment(tmp_path):
    done = subprocess.run(
        [str(BIN / "graph"), "--ros-args", "-p", "plant:duration_s:=0.2"],
        env=clean_env(tmp_path), cwd=tmp_path, capture_output=True, text=True, timeout=300,
        check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("200 steps to t=0.199 s"), done.stdout


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("name", NODE_EXECUTABLES)
def test_each_node_executable_starts_rcl_from_a_clean_environment(tmp_path, name):
    done = subprocess.run(
        [str(BIN / name), "--ros-args", "-p", f"{name}:no_such_parameter:=1"],
        env=clean_env(tmp_path), cwd=tmp_path, capture_output=True, text=True, timeout=300,
        check=False,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert f"error: {name}.no_such_parameter is not a parameter of {name}" in done.stderr
    assert not list(tmp_path.glob("runs/*")), "the recorder claimed a folder it did not use"


def test_a_fresh_directory_is_never_shared(tmp_path):
    names = [fresh_directory(tmp_path / "runs", "run_20260101_000000").name for _ in range(3)]
    assert names == ["run_20260101_000000", "run_20260101_000000-2", "run_20260101_000000-3"]
