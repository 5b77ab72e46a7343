"""Build script for the shaped_control ament_python package."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "shaped_control"

# Each ROS executable: `ros2 run shaped_control <name>` finds it in lib/shaped_control/.
EXECUTABLES = {
    "shaped-control": "shaped_control.cli:main",
    "recorder": "shaped_control.nodes.recorder:main",
    "replay": "shaped_control.nodes.replay:main",
    "trajectory": "shaped_control.nodes.trajectory:main",
    "shaper": "shaped_control.nodes.shaper:main",
    "controller": "shaped_control.nodes.controller:main",
    "plant": "shaped_control.nodes.plant:main",
    "graph": "shaped_control.nodes.graph:main",
    "live": "shaped_control.nodes.live:main",
    "mujoco_plant": "shaped_control.nodes.mujoco_plant:main",
    "command_shaper": "shaped_control.nodes.command_shaper:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/config/robots", sorted(glob("config/robots/*.yaml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
        (f"share/{PACKAGE}/layouts", sorted(glob("layouts/*"))),
        (f"share/{PACKAGE}/models", sorted(glob("models/*.xml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="shaped_control maintainers",
    maintainer_email="maintainers@shaped-control.org",
    description="Shaped-command control (input shaping + PID/SMC) as a ROS 2 node graph.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [f"{name} = {target}" for name, target in EXECUTABLES.items()],
    },
)
