"""The node spin loop and the one lifecycle of every executable.

``RosProcess`` is the start and stop sequence of a ROS process, as ros2's
``executors/composed.py`` writes it: a context and an EventsExecutor, nodes added, spun
until done or stopped, then one cleanup path (executor, nodes in reverse order, context).
``run_executable`` adds the command line around it: ``--help`` without ROS, the ROS
arguments read by ``shaped_control.config``, a ``ShapedControlError`` as one line
``error: ...`` with exit status 2. The node executables, the composed graph, the recorder
and replay all run this way.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from typing import Any, TypeVar

import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node

from shaped_control.bag.schemas import ENVIRONMENT_HINT
from shaped_control.config import RosArguments
from shaped_control.core.errors import ConfigError, ShapedControlError
from shaped_control.nodes import realtime_knobs
from shaped_control.nodes.params import refuse_undeclared, values_as_overrides
from shaped_control.nodes.realtime_knobs import LoopGc
from shaped_control.nodes.usage import (
    Usage,
    graph_parameter_names,
    make_parser,
    parse_command_line,
    rcl_message,
    report,
)
from shaped_control.startup import EXIT_INTERRUPTED, signal_seen

#: Longest wait of one spin_once (s): how quickly a stop request is noticed.
SPIN_TIMEOUT_S = 0.05
#: Longest wait (s) for the subscribers to acknowledge a node's last messages at its end.
ACK_TIMEOUT_S = 2.0

N = TypeVar("N", bound=Node)


def make_executor(context: Context | None = None) -> Executor:
    """The fastest executor that works here (EventsExecutor, driven by spin_once)."""
    return EventsExecutor(context=context)


def spin_until(
    executor: Executor,
    context: Context,
    done: Callable[[], bool] = lambda: False,
    between: Callable[[], None] = lambda: None,
) -> None:
    """Spin ``executor`` until ``done()`` or the context shuts down.

    A loop of ``spin_once``: ``EventsExecutor.spin()`` hangs with these wheels.
    ``between``: called after each ``spin_once``, between callbacks (the GC's turn).
    """
    while context.ok() and not done():
        executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        between()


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
    EventsExecutor runs a callback comes out as an unrelated RuntimeError. A SIGINT that
    came while the modules were imported (and that an import swallowed) sets it at once.
    """
    stop = SignalStop()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, stop.handle)
    if signal_seen():
        stop.handle(signal.SIGINT)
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


def require_ros_environment() -> None:
    """Refuse to start ROS without the environment that run.sh sets.

    The recorder and replay find message definitions through AMENT_PREFIX_PATH.
    """
    if not os.environ.get("AMENT_PREFIX_PATH"):
        raise ConfigError(
            f"AMENT_PREFIX_PATH is not set (no ROS 2 environment): {ENVIRONMENT_HINT}"
        )


@contextmanager
def _stderr_to_null() -> Iterator[None]:
    """Silence file descriptor 2 (rcl logs its own lines there before it raises)."""
    sys.stderr.flush()
    saved, null = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)


def check_ros_arguments(argv: Sequence[str]) -> None:
    """Have rcl read ``argv``'s ROS arguments as a start would, and start nothing.

    rcl reads params files by rules of its own (say, a list holds one type only); a
    program that runs several in turn checks them all first, so none is refused late.
    Raises ConfigError with rcl's reason.
    """
    require_ros_environment()
    context = Context()
    try:
        with _stderr_to_null():
            init_context(argv, context)
    finally:
        rclpy.try_shutdown(context=context)


class RosProcess:
    """A context, its executor and its nodes, with one cleanup path (``close``).

    ``stop``: the event of ``stop_on_signals``, made before the process so that a signal
    while the nodes start still ends it cleanly (rclpy installs no signal handler for a
    context of its own). Without it (a library user's process) nothing stops it but
    ``close``.
    """

    def __init__(self, argv: Sequence[str], stop: SignalStop | None = None) -> None:
        require_ros_environment()
        self.stop = stop if stop is not None else SignalStop()
        self._spun = False
        self.context = Context()
        init_context(argv, self.context)
        self.executor = make_executor(self.context)
        self.nodes: list[Node] = []
        self.loop_gc = LoopGc(enabled=False)  # run_node's --gc-off-loop replaces it

    def add(self, node: N) -> N:
        """Spin ``node`` on this process's executor; it is destroyed on ``close``."""
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin(self, done: Callable[[], bool] = lambda: False) -> None:
        """Spin until ``done()``, a signal, or the context shuts down.

        Raises KeyboardInterrupt if a SIGINT came before the first spin (while the process
        started): it ends as ``interrupted``, its nodes destroyed (a bag finished) on the way.
        """
        if not self._spun and self.stop.signum == signal.SIGINT:
            raise KeyboardInterrupt
        self._spun = True
        with suppress(KeyboardInterrupt, ExternalShutdownException):
            spin_until(
                self.executor, self.context, lambda: self.stop.is_set() or done(), self.loop_gc.tick
            )

    def close(self) -> None:
        """Shut the executor down, destroy the nodes (last first) and the context; idempotent."""
        self.executor.shutdown()
        for node in reversed(self.nodes):
            node.destroy_node()
        self.nodes.clear()
        rclpy.try_shutdown(context=self.context)


@contextmanager
def ros_process(argv: Sequence[str], stop: SignalStop | None = None) -> Iterator[RosProcess]:
    """A RosProcess for the ``with`` block, closed however the block ends."""
    process = RosProcess(argv, stop)
    try:
        yield process
    finally:
        process.close()


#: main(process, options, ros arguments) -> exit status, for ``run_executable``.
Main = Callable[[RosProcess, argparse.Namespace, RosArguments], int]


def run_executable(
    argv: Sequence[str] | None,
    usage: Usage,
    main: Main,
    parser: argparse.ArgumentParser | None = None,
) -> int:
    """Run an executable's ``main`` in a RosProcess; return its exit status.

    ``--help`` prints ``usage`` and returns 0 without starting ROS; an unknown argument,
    a bad params file, a bad value or any other ShapedControlError is one line
    ``error: ...`` and 2; a Ctrl-C while it starts (before its first spin), ``interrupted``
    and 130.
    """
    args = list(sys.argv if argv is None else argv)
    try:
        options, ros = parse_command_line(args, usage, parser)
    except SystemExit as done:  # --help (0) or an unknown argument (2)
        return int(done.code or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    stop = stop_on_signals()
    try:
        arguments = RosArguments.parse(ros)
        with ros_process(args, stop) as process:
            return main(process, options, arguments)
    except ShapedControlError as error:
        return report(error)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def run_node(
    factory: Callable[..., N],
    usage: Usage,
    args: Sequence[str] | None = None,
    *,
    options: Callable[[RosArguments], dict[str, Any]] | None = None,
    done: Callable[[N], bool] | None = None,
) -> int:
    """Start one loop node from the command line (``--ros-args ...``); return the exit code.

    The node is given the values that ``config`` reads for it (so it sees a params file as
    the simulator does) and refuses an override of a parameter it does not declare.
    ``options``: more keyword arguments of ``factory``, from the ROS arguments. ``done``:
    the node's run is over, and so is the process (its publishers' messages acknowledged
    first, so that a recorder gets the last ones). Stopped by a signal, it exits 0. The
    realtime knobs (``--sched``, ``--cpu-affinity``, ``--gc-off-loop``) apply once the
    node has started, before its first spin.
    """

    def main(process: RosProcess, parsed: argparse.Namespace, arguments: RosArguments) -> int:
        knobs = realtime_knobs.from_options(parsed)
        given = arguments.node_values(usage.prog)
        extra = {} if options is None else options(arguments)
        node = process.add(
            factory(
                context=process.context,
                parameter_overrides=values_as_overrides(given),
                **extra,
            )
        )
        shared = arguments.wildcard_names() & (graph_parameter_names() | set(usage.parameter_names))
        refuse_undeclared(node, usage.parameter_names, shared)
        over = (lambda: False) if done is None else (lambda: done(node))
        realtime_knobs.apply(knobs)
        process.loop_gc = LoopGc(knobs.gc_off_loop)
        process.loop_gc.start()
        try:
            process.spin(over)
        finally:
            process.loop_gc.stop()
        if over():
            for publisher in node.publishers:
                publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        return 0

    parser = make_parser(usage)
    realtime_knobs.add_arguments(parser)
    return run_executable(args, usage, main, parser)
