"""The rules the launch files apply before and after their processes, with no launch import.

launch_ros drops a ``parameters=[path]`` entry that is not a file with a warning only, so
a mistyped ``params_file:=`` would run every node on its defaults (another scenario) and
``ros2 launch`` would exit 0; and ``ros2 launch`` exits 0 whatever its processes' status.
The launch files therefore check the path themselves, and end the launch when a run's
process exits: by an exception (launch then shuts everything down and exits 1) if it
failed, else with a Shutdown. The functions here say what to do; the launch files do it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

__all__ = [
    "COMMAND_SHAPER_ARGUMENTS",
    "RUN_ARGUMENTS",
    "LaunchArgument",
    "LaunchRuleError",
    "end_launch",
    "exit_verdict",
    "require_params_file",
]


@dataclass(frozen=True)
class LaunchArgument:
    """A launch argument, as data: a launch file declares it with DeclareLaunchArgument.

    ``default`` None stands for the params file a launch file ships (a substitution that
    only the launch file can build).
    """

    name: str
    default: str | None
    description: str
    choices: tuple[str, ...] = ()

    def keywords(self, default_params: Any) -> dict[str, Any]:
        """DeclareLaunchArgument's keywords, ``default_params`` standing for ``None``."""
        keywords = {"default_value": default_params if self.default is None else self.default}
        keywords["description"] = self.description
        return keywords | ({"choices": list(self.choices)} if self.choices else {})


_FLAG = ("true", "false")
_MODES = ("lockstep", "realtime")

#: The arguments of graph.launch.py and nodes.launch.py (a run of the package's own loop).
RUN_ARGUMENTS = (
    LaunchArgument(
        "params_file", None, "ROS 2 params file of the run (a section per node and '/**')"
    ),
    LaunchArgument(
        "mode",
        "lockstep",
        "time model of every node: lockstep (sim time, reproducible) or realtime",
        _MODES,
    ),
    LaunchArgument("record", "false", "record every topic to an MCAP bag in output_dir", _FLAG),
    LaunchArgument("output_dir", "runs", "where record:=true writes the bag"),
    LaunchArgument(
        "live", "false", "serve the topics to Foxglove over WebSocket on live_port", _FLAG
    ),
    LaunchArgument("live_port", "8765", "WebSocket port of live:=true"),
)

#: The arguments of command_shaper.launch.py (the shaper in front of a robot's controller).
COMMAND_SHAPER_ARGUMENTS = (
    LaunchArgument(
        "params_file",
        None,
        "params file with a command_shaper section (joints, input, per-joint shapers)",
    ),
    LaunchArgument(
        "mode", "realtime", "realtime (the node's clock) or lockstep (paced by /clock)", _MODES
    ),
)


class LaunchRuleError(RuntimeError):
    """A launch must not go on: launch logs the message and ``ros2 launch`` exits 1."""


def require_params_file(path: str) -> str:
    """``path`` if it is a readable file; else LaunchRuleError naming it (no default run)."""
    if not os.path.isfile(path):
        why = "it does not exist" if not os.path.exists(path) else "it is not a file"
        raise LaunchRuleError(
            f"params_file:={path!r} cannot be read: {why} (launch_ros would drop it with a "
            "warning and run every node on its defaults, another scenario)"
        )
    if not os.access(path, os.R_OK):
        raise LaunchRuleError(f"params_file:={path!r} cannot be read: permission denied")
    return path


def exit_verdict(name: str, returncode: int | None, shutting_down: bool) -> str:
    """Why the launch ends now that process ``name`` exited with ``returncode``.

    Raises LaunchRuleError if the process failed (a status other than 0) while the launch
    was not already shutting down (a process stopped by the launch's own SIGINT may exit
    130 or -2: that is no failure of the run).
    """
    if returncode and not shutting_down:
        raise LaunchRuleError(
            f"{name} exited with status {returncode}: the run failed (see its output above)"
        )
    return f"{name} ended (status {returncode})"


def end_launch(event: Any, context: Any) -> list[Any]:
    """``on_exit`` of a launched process: a Shutdown that says why, or LaunchRuleError.

    ``event`` is launch's ProcessExited, ``context`` its LaunchContext.
    """
    from launch.actions import Shutdown  # noqa: PLC0415 (launch exists under ros2 launch only)

    verdict = exit_verdict(event.process_name, event.returncode, context.is_shutdown)
    return [Shutdown(reason=verdict)]
