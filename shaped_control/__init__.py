"""shaped_control: shaped-command control (input shaping + PID/SMC) for ROS 2."""

__version__ = "0.1.0"

from shaped_control.startup import guard_executable

guard_executable()  # a Ctrl-C or a missing ROS 2 environment while starting: one line
