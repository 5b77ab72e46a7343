"""The last word of an executable that dies before its own error handling runs.

Importing the package takes most of a second (numpy, rclpy); a Ctrl-C in that time, or a
ROS 2 environment that is not set up (rclpy or a message package cannot be imported),
would end in a traceback before any ``main`` could catch it. ``guard_executable``, called
when the package is imported, installs a ``sys.excepthook`` that turns those two into one
line, only in a process that is one of this package's executables (a library user's
hooks are left alone). Modules already loaded only (no ``__future__``, no pathlib): the
earlier it is installed, the shorter the start that a Ctrl-C can still catch unguarded.
"""

import _signal
import contextlib
import os
import sys
from types import FrameType, TracebackType

#: Exit status of a process stopped by SIGINT (128 + 2), as a shell reports it.
EXIT_INTERRUPTED = 130
#: Exit status of a usage or environment error.
EXIT_USAGE = 2
#: Top-level modules whose import fails when the ROS 2 environment is missing.
ROS_MODULES = ("rclpy", "rosidl", "rcl", "rmw", "ament_index_python", "builtin_interfaces")
_MSG_PACKAGE_SUFFIXES = ("_msgs", "_interfaces")


def program() -> str:
    """What this process runs: ``pkg.module`` for ``python -m``, else the script's name."""
    argv = list(getattr(sys, "orig_argv", sys.argv))
    if "-m" in argv[:-1]:
        return argv[argv.index("-m") + 1]
    return os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""


def _console_scripts() -> set[str]:
    """The names of this package's console scripts (setup.py's entry points)."""
    from importlib.metadata import entry_points  # noqa: PLC0415 (slow: only an executable's start)

    return {
        ep.name
        for ep in entry_points(group="console_scripts")
        if ep.value.startswith(__package__ + ".")
    }


def is_executable(name: str) -> bool:
    """Whether ``name`` (see ``program``) is one of this package's executables."""
    if name.startswith(__package__ + ".") or name == __package__:
        return True
    if not name or name.startswith("-") or name.endswith(".py"):
        return False
    return name in _console_scripts()


def is_ros_import_error(error: BaseException) -> bool:
    """Whether ``error`` says that a ROS 2 module or message package cannot be imported."""
    if not isinstance(error, ImportError):
        return False
    top = (error.name or "").partition(".")[0]
    return (
        top.startswith(ROS_MODULES)
        or top.endswith(_MSG_PACKAGE_SUFFIXES)
        or "librcl" in str(error)
        or "rclpy" in str(error)
    )


def ros_import_message(error: ImportError) -> str:
    """One line for a ROS 2 import that failed: what, and what to set up."""
    return (
        f"cannot import {error.name or 'a ROS 2 module'} ({' '.join(str(error).split())}): "
        f"this Python ({sys.executable}) does not see the ROS 2 Jazzy packages; start it "
        "through ./run.sh, source scripts/env.sh, or source a ROS 2 Jazzy setup.bash"
    )


#: The signals the guarded SIGINT handler saw: a Ctrl-C came, whatever it turned into.
_signals_seen: set[int] = set()


def _on_sigint(signum: int, frame: FrameType | None) -> None:
    """Python's own SIGINT handler, remembering that the signal came.

    A Ctrl-C inside a C extension's import (numpy's) can come out as an ImportError
    instead of a KeyboardInterrupt; the hook still knows it was the user's Ctrl-C.
    """
    _signals_seen.add(signum)
    _signal.default_int_handler(signum, frame)


def _hook(kind: type[BaseException], error: BaseException, trace: TracebackType | None) -> None:
    if isinstance(error, KeyboardInterrupt) or _signals_seen:
        message, status = "interrupted", EXIT_INTERRUPTED
    elif is_ros_import_error(error):
        message, status = f"error: {ros_import_message(error)}", EXIT_USAGE  # type: ignore[arg-type]
    else:
        sys.__excepthook__(kind, error, trace)
        return
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    os.write(2, (message + "\n").encode())
    os._exit(status)  # the interpreter is going down anyway; this sets the status


def guard_executable() -> None:
    """Install the hook if this process is one of the package's executables."""
    if sys.excepthook is sys.__excepthook__ and is_executable(program()):
        sys.excepthook = _hook
        if _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler:
            _signal.signal(_signal.SIGINT, _on_sigint)
