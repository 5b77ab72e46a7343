"""Running nodes: the spin loop and the ``main()`` of each single-node executable."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from shaped_control.core.errors import ConfigError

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


def stop_on_signals() -> threading.Event:
    """An event that SIGINT and SIGTERM set, for the spin loop to check.

    Nothing is raised inside callbacks: a KeyboardInterrupt thrown while the C++
    EventsExecutor runs a callback comes out as an unrelated RuntimeError.
    """
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    return stop


def run_node(factory: Callable[[Context], Node], args: Sequence[str] | None = None) -> int:
    """Start one node from the command line (``--ros-args ...``); return the exit code."""
    context = Context()
    rclpy.init(args=list(sys.argv if args is None else args), context=context)
    try:
        node = factory(context)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        rclpy.try_shutdown(context=context)
        return 2
    stop = stop_on_signals()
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
