"""shaped_control: shaped-command control (input shaping + PID/SMC) for ROS 2."""

__version__ = "0.1.0"
