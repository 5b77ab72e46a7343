"""The last word of an executable that dies before its own error handling runs.

Importing the package takes most of a second (numpy, scipy, rclpy); a Ctrl-C in that
time, or a ROS 2 environment that is not set up (rclpy or a message package cannot be
imported), would end in a traceback before any ``main`` could catch it, or be lost: a
KeyboardInterrupt raised inside an extension module's import can come out as an
ImportError that an optional-import fallback swallows, and the process runs on.
``guard_executable``, called when the package is imported, installs a SIGINT handler that
ends the process at once with ``interrupted`` and status 130 while a module is being
imported (nothing is open then that would need closing), and raises KeyboardInterrupt as
Python does elsewhere; and a ``sys.excepthook`` that turns an uncaught Ctrl-C or a missing
ROS 2 environment into one line. Only in a process that is one of this package's
executables (a library user's handlers and hooks are left alone). An executable started
straight from the venv's ``bin`` (without scripts/env.sh) also sets up its own ROS 2
environment (``set_up_environment``), before rclpy is imported. Modules already loaded
only (no ``__future__``, no pathlib): the earlier it is installed, the shorter the start
that a Ctrl-C can still catch unguarded (Python's own start, before the package is
imported, stays Python's).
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
#: The middleware that scripts/env.sh chooses (the one the wheels ship), unless one is set.
DEFAULT_RMW = "rmw_fastrtps_cpp"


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


def _importing(frame: FrameType | None) -> bool:
    """Whether ``frame`` or a caller of it is the import machinery (a module is loading)."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib._bootstrap"):
            return True
        frame = frame.f_back
    return False


def _exit(message: str, status: int) -> None:
    """Flush what was printed, write ``message`` to stderr, end the process with ``status``."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    os.write(2, (message + "\n").encode())
    os._exit(status)  # the interpreter is going down anyway; this sets the status


#: Files open that a KeyboardInterrupt's clean-up must finish (bags being written).
_open_files: set[int] = set()


def opened(handle: object) -> None:
    """``handle`` (a bag writer) is open: a Ctrl-C must now unwind, not end at once."""
    _open_files.add(id(handle))


def closed(handle: object) -> None:
    """``handle`` is finished (see ``opened``)."""
    _open_files.discard(id(handle))


def _on_sigint(signum: int, frame: FrameType | None) -> None:
    """SIGINT while the package starts: end at once inside an import, else KeyboardInterrupt.

    Inside an import the KeyboardInterrupt could be turned into an ImportError and
    swallowed by a fallback; if no bag is open, nothing needs finishing, so the process
    ends now. Elsewhere it is Python's own handler, remembering that the signal came.
    """
    _signals_seen.add(signum)
    if not _open_files and _importing(frame):
        _exit("interrupted", EXIT_INTERRUPTED)
    _signal.default_int_handler(signum, frame)


def signal_seen() -> bool:
    """Whether a SIGINT reached the start-up handler (whatever became of it)."""
    return bool(_signals_seen)


def _hook(kind: type[BaseException], error: BaseException, trace: TracebackType | None) -> None:
    if isinstance(error, KeyboardInterrupt) or _signals_seen:
        message, status = "interrupted", EXIT_INTERRUPTED
    elif is_ros_import_error(error):
        message, status = f"error: {ros_import_message(error)}", EXIT_USAGE  # type: ignore[arg-type]
    else:
        sys.__excepthook__(kind, error, trace)
        return
    _exit(message, status)


def set_up_environment(prefix: str = sys.prefix) -> bool:
    """Set what scripts/env.sh sets, for an executable started without it; True if it did.

    The venv that holds the ROS 2 wheels is an ament prefix (``share/ament_index``): with
    AMENT_PREFIX_PATH unset, rcl finds no middleware and no message definitions. Set here,
    in the process's own environment before rclpy is imported, it is what rcl reads. An
    environment already set up (env.sh, a ROS 2 setup.bash) is left as it is.
    """
    if os.environ.get("AMENT_PREFIX_PATH"):
        return False
    if not os.path.isdir(os.path.join(prefix, "share", "ament_index")):
        return False  # not an ament prefix: the hook's one line says what to set up
    os.environ["AMENT_PREFIX_PATH"] = prefix
    os.environ.setdefault("RMW_IMPLEMENTATION", DEFAULT_RMW)
    # the matrices are small: BLAS threads only contend for the cores (numpy not loaded yet)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    return True


def guard_executable() -> None:
    """Install the hook and the SIGINT handler if this is one of the package's executables.

    The hook and the handler go in first (finding the console scripts takes a while) and
    are taken back out if this process is not one of them; an executable then sets up its
    ROS 2 environment (``set_up_environment``).
    """
    if sys.excepthook is not sys.__excepthook__:
        return
    guarded = _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler
    sys.excepthook = _hook
    if guarded:
        _signal.signal(_signal.SIGINT, _on_sigint)
    if not is_executable(program()):
        sys.excepthook = sys.__excepthook__
        if guarded:
            _signal.signal(_signal.SIGINT, _signal.default_int_handler)
        return
    set_up_environment()
