"""`colcon build` gives an install tree that ament_index and `ros2 run` resolve."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from node_helpers import SHORT_TRAJECTORY, WAIT_S, write_params

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
COLCON = Path(sys.executable).with_name("colcon")


def executables() -> list[str]:
    """The names in setup.py's EXECUTABLES."""
    tree = ast.parse((ROOT / "setup.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and node.targets[0].id == "EXECUTABLES":
            return list(ast.literal_eval(node.value))
    raise AssertionError("setup.py has no EXECUTABLES")


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("colcon")
    command = [str(COLCON), "--log-base", str(base / "log"), "build", "--base-paths", str(ROOT)]
    command += ["--build-base", str(base / "build"), "--install-base", str(base / "install")]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    log = (base / "log" / "latest_build" / "logger_all.log").read_text(encoding="utf-8")
    assert "with type 'ros.ament_python' and name 'shaped_control'" in log
    return base / "install" / "shaped_control"


def install_env(prefix: Path) -> dict[str, str]:
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([str(prefix), env.get("AMENT_PREFIX_PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")])
    return env


def test_ament_index_finds_the_package_and_every_executable(install, monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", install_env(install)["AMENT_PREFIX_PATH"])
    assert Path(get_package_prefix("shaped_control")) == install
    share = Path(get_package_share_directory("shaped_control"))
    assert (share / "package.xml").is_file()
    assert sorted(p.name for p in (share / "config").glob("*.yaml")) == sorted(
        p.name for p in (ROOT / "config").glob("*.yaml")
    )
    lib = install / "lib" / "shaped_control"
    for name in executables():
        assert os.access(lib / name, os.X_OK), f"{name} is not in {lib}"


def test_launch_files_and_layouts_are_installed_to_share(install):
    share = install / "share" / "shaped_control"
    for folder, pattern in (("launch", "*.launch.py"), ("layouts", "*")):
        installed = sorted(p.name for p in (share / folder).glob(pattern))
        assert installed == sorted(p.name for p in (ROOT / folder).glob(pattern)), folder
        assert installed, f"nothing in {folder}/"
    assert {"graph.launch.py", "nodes.launch.py"} <= {p.name for p in (share / "launch").iterdir()}


def test_graph_executable_runs_from_the_install_tree(install, tmp_path):
    env = install_env(install)
    where = subprocess.run(
        [sys.executable, "-c", "import shaped_control; print(shaped_control.__file__)"],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
    )
    assert where.stdout.startswith(str(install)), where.stdout
    params = write_params(
        tmp_path / "short.yaml",
        {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 0.5}, "shaper": {"type": "zvd"}},
    )
    graph = install / "lib" / "shaped_control" / "graph"
    done = subprocess.run(
        [str(graph), "--ros-args", "--params-file", str(params)],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=WAIT_S,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.startswith("500 steps to t=0.499 s"), done.stdout
