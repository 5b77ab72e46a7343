"""Build script for the shaped_control ament_python package."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "shaped_control"

# Each ROS executable: `ros2 run shaped_control <name>` finds it in lib/shaped_control/.
# Each node executable starts through nodes.entry, which answers --help without ROS.
EXECUTABLES = {
    "shaped-control": "shaped_control.cli:main",
    "recorder": "shaped_control.nodes.entry:recorder",
    "replay": "shaped_control.nodes.entry:replay",
    "trajectory": "shaped_control.nodes.entry:trajectory",
    "shaper": "shaped_control.nodes.entry:shaper",
    "controller": "shaped_control.nodes.entry:controller",
    "plant": "shaped_control.nodes.entry:plant",
    "graph": "shaped_control.nodes.entry:graph",
    "live": "shaped_control.nodes.entry:live",
    "mujoco_plant": "shaped_control.nodes.entry:mujoco_plant",
    "command_shaper": "shaped_control.nodes.entry:command_shaper",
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
