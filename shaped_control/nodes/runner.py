"""Running nodes: the spin loop and the ``main()`` of each single-node executable."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node

from shaped_control.core.errors import ConfigError
from shaped_control.nodes.params import refuse_undeclared
from shaped_control.nodes.usage import (
    Usage,
    check_ros_arguments,
    graph_parameter_names,
    parse_command_line,
    rcl_message,
    report,
    wildcard_names,
)

#: Longest wait of one spin_once (s): how quickly a stop request is noticed.
SPIN_TIMEOUT_S = 0.05


def make_executor(context: Context | None = None) -> Executor:
    """The fastest executor that works here (EventsExecutor, driven by spin_once)."""
    return EventsExecutor(context=context)


def spin_until(
    executor: Executor, context: Context, done: Callable[[], bool] = lambda: False
) -> None:
    """Spin ``executor`` until ``done()`` or the context shuts down.

    A loop of ``spin_once``: ``EventsExecutor.spin()`` hangs with these wheels.
    """
    while context.ok() and not done():
        executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)


class SignalStop(threading.Event):
    """An event set by a signal; ``signum`` says which (None: not by a signal)."""

    def __init__(self) -> None:
        super().__init__()
        self.signum: int | None = None

    def handle(self, signum: int, _frame: object = None) -> None:
        """The signal handler: remember the first signal and set the event."""
        if self.signum is None:
            self.signum = signum
        self.set()


def stop_on_signals() -> SignalStop:
    """An event that SIGINT and SIGTERM set, for the spin loop to check.

    Nothing is raised inside callbacks: a KeyboardInterrupt thrown while the C++
    EventsExecutor runs a callback comes out as an unrelated RuntimeError.
    """
    stop = SignalStop()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, stop.handle)
    return stop


def init_context(argv: Sequence[str], context: Context | None = None, **options: Any) -> None:
    """``rclpy.init``; rcl's errors (bad ROS arguments, a params file) become ConfigError.

    The message says in one line what is wrong, without rcl's source locations.
    """
    try:
        rclpy.init(args=list(argv), context=context, **options)
    except rclpy_implementation.UnknownROSArgsError as error:
        unknown = str(error).strip("[]").replace("'", "")
        raise ConfigError(f"unknown ROS arguments: {unknown}") from None
    except rclpy_implementation.RCLError as error:
        raise ConfigError(f"ROS refused the arguments: {rcl_message(error)}") from None


def run_node(
    factory: Callable[[Context], Node],
    usage: Usage,
    args: Sequence[str] | None = None,
    **init_options: Any,
) -> int:
    """Start one node from the command line (``--ros-args ...``); return the exit code.

    ``--help`` prints ``usage`` and returns 0 without starting ROS. A bad params file, a
    bad value or a parameter the node does not declare is one line ``error: ...`` and 2.
    """
    argv = list(sys.argv if args is None else args)
    try:
        _, ros = parse_command_line(argv, usage)
    except SystemExit as done:  # --help (0) or an unknown argument (2)
        return int(done.code or 0)
    try:
        files = check_ros_arguments(ros)
    except ConfigError as error:
        return report(error)
    stop = stop_on_signals()  # before the node: a signal while it starts ends it cleanly
    context = Context()
    try:
        init_context(argv, context, **init_options)
        node = factory(context)
    except ConfigError as error:
        rclpy.try_shutdown(context=context)
        return report(error)
    try:
        shared = wildcard_names(files) & (graph_parameter_names() | set(usage.parameter_names))
        refuse_undeclared(node, usage.parameter_names, shared)
    except ConfigError as error:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        return report(error)
    executor = make_executor(context)
    executor.add_node(node)
    try:
        spin_until(executor, context, stop.is_set)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return 0
