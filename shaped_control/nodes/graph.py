"""The whole graph composed in one process: trajectory, shaper, controller, plant (+ recorder).

All nodes share one context and one EventsExecutor (the fastest executor that works with
these wheels; ``spin()`` hangs), which spins in C++ until the run is over: the plant's
step callback looks at the end rule, so no Python loop runs between two events. One params file
(``--ros-args --params-file FILE``, sections per node and ``/**``) configures every node,
the same file a single node takes. The run ends by itself when the plant reaches
``duration_s``, or, with ``duration_s = 0``, when the shaped trajectory is over and the
plant has settled; ``keep_running`` ignores both and runs until SIGINT (keeping the last
KEPT_STEPS steps of history, so that its memory stays flat). Before the first step the
graph waits for every subscriber it has discovered (a recorder) to match.

From Python: ``run_graph("config/pid_zv.yaml")`` returns the recorded x1, x2 and u.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.task import Future

from shaped_control import wire
from shaped_control.bag.analysis import run_info_record
from shaped_control.config import RosArguments, resolve_ros_arguments, split_ros_args
from shaped_control.core.errors import ConfigError, ShapedControlError
from shaped_control.core.metrics import RunSignals
from shaped_control.core.parameters import NODES, WILDCARD, NodeValues, TimeModel, node_parameters
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import StateHistory
from shaped_control.nodes import messages, realtime_knobs
from shaped_control.nodes.controller import ControllerNode
from shaped_control.nodes.live import LiveBridge, LiveServer, await_client
from shaped_control.nodes.live_options import add_live_argument, add_wait_argument
from shaped_control.nodes.params import values_as_overrides
from shaped_control.nodes.plant import PlantNode
from shaped_control.nodes.realtime_knobs import LoopGc
from shaped_control.nodes.recorder import Recorder
from shaped_control.nodes.shaper import ShaperNode
from shaped_control.nodes.spin import SPIN_TIMEOUT_S, RosProcess, SignalStop, stop_on_signals
from shaped_control.nodes.trajectory import TrajectoryNode
from shaped_control.nodes.usage import (
    Usage,
    describe_parameters,
    graph_parameter_names,
    make_parser,
    parse_command_line,
    report,
    topic,
)

#: Topics of the control loop: each needs a matched subscriber before the first step.
LOOP_TOPICS = frozenset(
    {
        messages.CLOCK,
        messages.REFERENCE_RAW,
        messages.REFERENCE_SHAPED,
        messages.MEASURED,
        messages.EFFORT,
    }
)
#: Wall time (s) to keep spinning after the end, so the last messages reach a recorder.
DRAIN_S = 0.2
#: Realtime: a loop rate below this fraction of the control rate is named in the summary.
LATE_FRACTION = 0.95
#: Longest wall time (s) to wait for the nodes to discover each other.
DISCOVERY_TIMEOUT_S = 10.0
#: Longest wall time (s) to wait for other subscribers of the graph's topics (a recorder
#: of another process) to match before the first step; the run then starts without them.
SUBSCRIBER_WAIT_S = 5.0
#: With ``wait_for_recorder``: longest wall time (s) to wait for a recorder to appear.
RECORDER_WAIT_S = 10.0
#: Steps of plant and shaper history a ``keep_running`` graph keeps (its memory is flat).
KEPT_STEPS = 30_000
#: Steps of history any other run keeps (about 350 bytes a step): the paper's runs are
#: 10,000 to 16,000 steps; a longer run's result covers its last MAX_KEPT_STEPS.
MAX_KEPT_STEPS = 1_000_000

PathLike = str | os.PathLike[str]


@dataclass(frozen=True)
class GraphResult(StateHistory):
    """What the plant saw, one row per step k: t_k, the state X_k and the effort u_k applied.

    ``raw_pos`` and ``shaped_pos`` are the references the shaper handled at the same t_k
    (lockstep; NaN where it handled none), so the live metrics need no bag.
    """

    t_s: np.ndarray  # (n,)
    state: np.ndarray  # (n, 4): x1, v1, x2, v2 (m, m/s) at t_k, before u_k acts
    effort_n: np.ndarray  # (n,) applied
    command_n: np.ndarray  # (n,) the controller's command before any clamp
    raw_pos: np.ndarray  # (n,)
    shaped_pos: np.ndarray  # (n,)
    umax_n: float  # the effective limit: the tighter of the controller's and the plant's
    wall_s: float  # wall time from the first step to the end
    finished: bool  # False: stopped by a wall timeout or SIGINT before the end
    diagnostics: dict[str, int] = field(default_factory=dict)  # drop and timeout counts
    #: (steps, first t_k in s) of the whole run when the rows hold only its last steps
    #: (keep_running keeps KEPT_STEPS, any run at most MAX_KEPT_STEPS); None: every step.
    whole_run: tuple[int, float] | None = None
    recording: str = ""  # what the bag lacks (lost messages, a write failure); empty: nothing

    def signals(self) -> RunSignals:
        """The live signals of this run, for ``compute_metrics``."""
        return RunSignals(
            t_s=self.t_s,
            raw_pos=self.raw_pos,
            shaped_pos=self.shaped_pos,
            x1=self.x1,
            x2=self.x2,
            effort_n=self.effort_n,
            umax_n=self.umax_n,
            command_n=self.command_n,
        )

    @property
    def steps_and_run_s(self) -> tuple[int, float]:
        """Steps of the whole run and its time from the first sample (s)."""
        kept = len(self.t_s)
        if not kept:
            return 0, 0.0
        steps, first_s = self.whole_run or (kept, float(self.t_s[0]))
        return steps, float(self.t_s[-1] - first_s)

    @property
    def cycles_per_s(self) -> float:
        """Steps of the whole run per wall-clock second."""
        return self.steps_and_run_s[0] / self.wall_s if self.wall_s > 0.0 else 0.0


class Graph:
    """The four nodes (and optionally a recorder) composed on one executor.

    ``params_file``: a ROS 2 params file; ``values``: ``{node: {name: value}}`` on top of it
    (``/**`` for every node); ``args``: more command-line arguments (``--ros-args ...``);
    ``recorder``: parameters of a recorder node to add (None: no recorder); ``live``: a
    live server to forward the graph's topics to (None: no live view).
    Raises ConfigError if a params file is missing or not in the params layout, if it or
    an override names an unknown section or parameter or a parameter is invalid, or if
    the recorder cannot write its bag.
    """

    def __init__(
        self,
        params_file: PathLike | None = None,
        *,
        values: Mapping[str, Mapping[str, Any]] | None = None,
        args: Sequence[str] = (),
        recorder: Mapping[str, Any] | None = None,
        stop: SignalStop | None = None,
        live: LiveServer | None = None,
    ) -> None:
        argv = ["graph", *args]
        if params_file is not None:
            argv += ["--ros-args", "--params-file", os.fspath(params_file)]
        arguments = RosArguments.parse(split_ros_args(argv[1:])[1])
        #: The run's parameters, resolved once; each node is given its values from here.
        self.config = resolve_ros_arguments(arguments, values)
        self.process = RosProcess(argv, stop)
        self.context = self.process.context
        try:
            self.trajectory = self._add(TrajectoryNode, "trajectory")
            self.shaper = self._add(ShaperNode, "shaper", record_history=True)
            self.controller = self._add(ControllerNode, "controller", record_history=True)
            self.plant = self._add(PlantNode, "plant", autostart=False, record_history=True)
            self.recorder = None if recorder is None else self._add_recorder(recorder)
            if self.recorder is not None:
                self.recorder.add_metadata(wire.RUN_INFO, self.run_info())
            self.live = None if live is None else self._add_live(live)
        except BaseException:
            self.close()
            raise
        #: the scenario of the nodes' current values, and its n_steps (read once a step)
        self._scenario: tuple[tuple[NodeValues, ...], Scenario, int] | None = None
        self._started_wall = 0.0
        self._ended_wall = 0.0
        self._first_t_s: float | None = None  # t_0 of a bounded history, once stepped

    @property
    def loop_nodes(self) -> tuple[Node, ...]:
        """The four nodes of the control loop, in the order of ``parameters.NODES``."""
        return (self.trajectory, self.shaper, self.controller, self.plant)

    def _add(self, kind: type[Node], name: str, **kwargs: Any) -> Any:
        overrides = values_as_overrides(self.config.values[name])
        return self.process.add(kind(context=self.context, parameter_overrides=overrides, **kwargs))

    def _add_recorder(self, parameters: Mapping[str, Any]) -> Node:
        given = {**self.config.node_values("recorder"), **parameters}
        return self.process.add(
            Recorder(
                context=self.context,
                parameter_overrides=values_as_overrides(given),
                shared=graph_parameter_names(),  # what /** and -p may set for the other nodes
            )
        )

    def _add_live(self, server: LiveServer) -> LiveBridge:
        return self.process.add(LiveBridge(server, context=self.context))

    @property
    def scenario(self) -> Scenario:
        """The run as its nodes are configured now (rebuilt after a runtime change).

        It says when the run ends and which actuator limit applies.
        """
        return self._current()[1]

    def _current(self) -> tuple[tuple[NodeValues, ...], Scenario, int]:
        """The nodes' values, their scenario and its n_steps, rebuilt after a change."""
        trajectory, shaper, controller, plant = self.loop_nodes
        current = (
            trajectory.parameters.values,
            shaper.parameters.values,
            controller.parameters.values,
            plant.parameters.values,
        )  # looked at once a step: the same objects until a parameter changes
        cached = self._scenario
        if cached is None or current != cached[0]:  # a tuple compares identical items first
            scenario = Scenario.from_values(dict(zip(NODES, current, strict=True)))
            self._scenario = cached = (current, scenario, scenario.n_steps)
        return cached

    def run_info(self) -> dict[str, str]:
        """What a bag of this run needs besides its topics: every node's values (JSON)."""
        nodes = zip(NODES, self.loop_nodes, strict=True)
        return run_info_record({role: node.parameters.values for role, node in nodes})

    @property
    def lockstep(self) -> bool:
        """Whether the graph runs in lockstep (else realtime)."""
        return self.scenario.time_model is TimeModel.LOCKSTEP

    def spin_once(self, timeout_sec: float = SPIN_TIMEOUT_S) -> None:
        """Handle one event (or wait up to ``timeout_sec``)."""
        self.process.executor.spin_once(timeout_sec=timeout_sec)

    def _stopped(self, stop: threading.Event | None) -> bool:
        return self.process.stop.is_set() or (stop is not None and stop.is_set())

    def unmatched(self) -> tuple[list[str], list[str]]:
        """What the first step waits for: (links of the loop, topics with unmatched subscribers).

        Each link of the loop needs a subscriber and a publisher; a recorder of the graph
        must have subscribed to every topic; and every subscriber the graph has discovered
        (a recorder of another process) should be matched, or it misses the first steps.
        """
        loop: list[str] = []
        if self.recorder is not None:
            topics = set(messages.TOPICS) - ({messages.CLOCK} if not self.lockstep else set())
            if not topics <= set(self.recorder.recorded_topics):
                loop.append("the recorder's subscriptions")
        others: set[str] = set()
        for node in self.loop_nodes:
            for publisher in node.publishers:
                topic = publisher.topic_name
                if topic not in messages.TOPICS:
                    continue
                matched = publisher.get_subscription_count()
                if topic in LOOP_TOPICS and matched < 1:
                    loop.append(f"a subscriber of {topic}")
                elif matched < node.count_subscribers(topic):
                    others.add(topic)
            for subscription in node.subscriptions:
                topic = subscription.topic_name
                if topic in messages.TOPICS and subscription.get_publisher_count() < 1:
                    loop.append(f"a publisher of {topic}")
        return loop, sorted(others)

    def ready(self) -> bool:
        """Whether every publisher of the graph has matched every subscriber, both ways."""
        loop, others = self.unmatched()
        return not loop and not others

    def _recorder_seen(self) -> bool:
        """Whether a node named ``recorder`` (any process) subscribes to every graph topic.

        Every topic the graph publishes: a recorder subscribes to them one by one as it
        discovers them, and one that has some of them only would miss the first steps of
        the others.
        """
        wanted = {
            publisher.topic_name
            for node in self.loop_nodes
            for publisher in node.publishers
            if publisher.topic_name in messages.TOPICS
        }
        for name, namespace in self.plant.get_node_names_and_namespaces():
            if name == "recorder":
                topics = self.plant.get_subscriber_names_and_types_by_node(name, namespace)
                if wanted <= {topic for topic, _ in topics}:
                    return True
        return False

    def wait_ready(
        self,
        timeout_s: float = DISCOVERY_TIMEOUT_S,
        stop: threading.Event | None = None,
        wait_for_recorder: bool = False,
    ) -> bool:
        """Spin until ``ready()`` (True) or ``stop`` is set (False).

        Other subscribers are waited for SUBSCRIBER_WAIT_S at most (then the run starts,
        with a warning); ``wait_for_recorder`` first waits up to RECORDER_WAIT_S for a
        recorder to appear and subscribe to every topic. Raises ConfigError if the loop's
        own links take over ``timeout_s``.
        """
        logger = self.plant.get_logger()
        started = time.monotonic()
        told: set[str] = set()
        while True:
            now = time.monotonic()
            loop, others = self.unmatched()
            if wait_for_recorder and self.recorder is None and not self._recorder_seen():
                if now - started > RECORDER_WAIT_S:
                    logger.warning(
                        f"no recorder subscribed to every topic in {RECORDER_WAIT_S:g} s: starting"
                    )
                    wait_for_recorder = False
                elif "recorder" not in told:
                    told.add("recorder")
                    logger.info(f"waiting up to {RECORDER_WAIT_S:g} s for a recorder to appear")
                others = others or ["a recorder"]
            if not loop and not others:
                return True
            if not loop and now - started > SUBSCRIBER_WAIT_S and not wait_for_recorder:
                logger.warning(
                    f"starting although the subscribers of {', '.join(others)} did not match "
                    f"in {SUBSCRIBER_WAIT_S:g} s: a recorder may miss their first messages"
                )
                return True
            if not loop and others and "others" not in told:
                told.add("others")
                logger.info(
                    f"waiting up to {SUBSCRIBER_WAIT_S:g} s for the subscribers of "
                    f"{', '.join(others)} (a recorder?) to match before the first step"
                )
            if self._stopped(stop):
                return False
            if loop and now - started > timeout_s:
                raise ConfigError(f"the graph's nodes did not discover each other in {timeout_s} s")
            self.spin_once(0.01)

    def start(self, stop: threading.Event | None = None, wait_for_recorder: bool = False) -> None:
        """Wait for discovery, then (lockstep) publish the first state (not if ``stop``)."""
        ready = self.wait_ready(stop=stop, wait_for_recorder=wait_for_recorder)
        self._started_wall = time.monotonic()
        if ready and self.lockstep:
            self.plant.start()

    @property
    def finished(self) -> bool:
        """Whether the run is over, by the Scenario's end rule (or the plant has stopped)."""
        plant = self.plant
        if plant.done:
            return True
        _, scenario, n_steps = self._current()
        # before n_steps no run is complete (run_complete's first rule), so the end rule is
        # asked only from there on: the step callback looks at it once a step
        return plant.step_index >= n_steps and scenario.is_complete(plant.step_index, plant.state)

    def run(
        self,
        *,
        keep_running: bool = False,
        wall_timeout_s: float | None = None,
        stop: threading.Event | None = None,
        wait_for_recorder: bool = False,
        keep_steps: int | None = None,
    ) -> GraphResult:
        """Start and spin until finished (or ``stop`` is set, or ``wall_timeout_s``).

        ``keep_running``: ignore the end rule. ``keep_steps``: the steps of history kept
        (default KEPT_STEPS with keep_running, else MAX_KEPT_STEPS); a result of a longer
        run covers its last steps and says so in ``whole_run``.
        ``wait_for_recorder``: wait for a recorder of another process before the first step.
        """
        if keep_steps is None:
            keep_steps = KEPT_STEPS if keep_running else MAX_KEPT_STEPS
        self._keep_last_steps(keep_steps)
        self.start(stop, wait_for_recorder)
        deadline = None if wall_timeout_s is None else time.monotonic() + wall_timeout_s

        def over() -> bool:
            """Whether the run ends now: stopped, past the deadline or finished by the end rule."""
            return (
                self._stopped(stop)
                or (deadline is not None and time.monotonic() > deadline)
                or (not keep_running and self.finished)
            )

        self._spin_until(over)
        finished = not keep_running and self.finished
        self.plant.stop()
        self._ended_wall = time.monotonic()
        for node in self.loop_nodes:  # a final status: a run shorter than the diagnostics
            node.publish_diagnostics()  # period would leave none in its bag
        if self.recorder is not None:
            self._drain()
        return self.result(finished)

    def _spin_until(self, over: Callable[[], bool]) -> None:
        """Spin the executor until ``over()`` (or the context ends, or Ctrl-C).

        The executor spins in C++ until the run is over (a step ends it, in the plant's
        step callback); it comes back after SPIN_TIMEOUT_S without events, so that a
        stalled loop still sees a stop, the deadline and the context.
        """
        end = Future()

        def after_step() -> None:
            if self._first_t_s is None and self.plant.history:
                self._first_t_s = self.plant.history[0][0] / messages.NS_PER_S
            if over() and not end.done():
                end.set_result(None)
            self.process.loop_gc.tick()  # --gc-off-loop: the executor stays in C++ all run

        self.plant.on_step = after_step
        try:
            while not end.done() and not over() and self.context.ok():
                self.process.executor.spin_until_future_complete(end, SPIN_TIMEOUT_S)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            self.plant.on_step = None

    def _keep_last_steps(self, steps: int) -> None:
        """Bound the plant's and the shaper's histories to ``steps``."""
        # the shaper is a step ahead of the plant: one more keeps every row's references
        kept_nodes = ((self.plant, steps), (self.shaper, steps + 1), (self.controller, steps))
        for node, kept in kept_nodes:
            if node.history is not None and not isinstance(node.history, deque):
                node.history = deque(node.history, maxlen=kept)

    def _drain(self) -> None:
        """Spin for DRAIN_S so that the messages still in flight are delivered."""
        deadline = time.monotonic() + DRAIN_S
        while self.context.ok() and time.monotonic() < deadline:
            self.spin_once(0.01)

    def result(self, finished: bool = True) -> GraphResult:
        """The plant's history so far."""
        history = np.array(self.plant.history or [], dtype=float).reshape(-1, 7)
        references = {int(t): (raw, shaped) for t, raw, shaped in self.shaper.history or []}
        stamps = history[:, 0].astype(np.int64)
        paired = np.array([references.get(int(t), (np.nan, np.nan)) for t in stamps]).reshape(-1, 2)
        commanded = dict(zip(stamps.tolist(), history[:, 6].tolist(), strict=True))
        commanded.update(self.controller.history or ())  # the law's output where it clamped
        counts = {
            **{f"controller_{k}": v for k, v in self.controller.drops.by_reason().items()},
            **{f"plant_{k}": v for k, v in self.plant.drops.by_reason().items()},
            "controller_zero_effort_steps": self.controller.zero_effort_steps,
            "plant_step_timeouts": self.plant.step_timeouts,
            "plant_clamped_steps": self.plant.clamped_steps,
        }
        steps = self.plant.step_index
        whole_run = None
        if len(history) < steps:  # the history kept only the last steps
            whole_run = (steps, self._first_t_s or 0.0)
        return GraphResult(
            t_s=history[:, 0] / messages.NS_PER_S,
            state=history[:, 1:5],
            effort_n=history[:, 5],
            command_n=np.array([commanded[t] for t in stamps.tolist()], dtype=float),
            raw_pos=paired[:, 0],
            shaped_pos=paired[:, 1],
            umax_n=self.scenario.umax_n,
            wall_s=self._ended_wall - self._started_wall,
            finished=finished,
            diagnostics=counts,
            whole_run=whole_run,
            recording=self.recorder.problems() if self.recorder is not None else "",
        )

    def close(self) -> None:
        """Destroy the nodes (a recorder finishes its bag) and shut the context down."""
        self.process.close()

    def __enter__(self) -> Graph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def run_graph(
    params_file: PathLike | None = None,
    *,
    values: Mapping[str, Mapping[str, Any]] | None = None,
    args: Sequence[str] = (),
    recorder: Mapping[str, Any] | None = None,
    keep_running: bool = False,
    wall_timeout_s: float | None = None,
) -> GraphResult:
    """Run the composed graph once and return the plant's x1, x2 and u per step.

    ``params_file`` and ``values`` (``{node: {name: value}}``, applied on top) configure
    the nodes; ``recorder`` adds a recorder node with these parameters. Raises ConfigError
    if a parameter is invalid.
    """
    with Graph(params_file, values=values, args=args, recorder=recorder) as graph:
        return graph.run(keep_running=keep_running, wall_timeout_s=wall_timeout_s)


def summary(graph: Graph, result: GraphResult) -> str:
    """The graph's final line: steps, run time, rate, controller and shaper, peak effort.

    The run time is counted from the first sample (in realtime the stamps are wall-clock
    time); in realtime a loop slower than the control rate is named.
    """
    kept = len(result.t_s)
    steps, run_s = result.steps_and_run_s
    controller = graph.controller.parameters.values["type"]
    shaper = graph.shaper.parameters.values["type"]
    peak = "peak |u|" if result.whole_run is None else f"over the last {kept} steps: peak |u|"
    rate = steps / result.wall_s if result.wall_s > 0.0 else 0.0
    line = (
        f"{steps} steps to t={run_s:.3f} s in {result.wall_s:.2f} s wall ({rate:.0f} steps/s); "
        f"controller {controller}, shaper {shaper}; "
        f"{peak} = {np.abs(result.effort_n).max(initial=0.0):.2f} N"
    )
    if not graph.lockstep and steps and result.wall_s > 0.0:
        rate_hz = 1.0 / graph.plant.parameters.values["control_period_s"]
        if rate < LATE_FRACTION * rate_hz:
            line += (
                f"; {rate:.0f} steps/s for a {rate_hz:.0f} Hz loop: "
                "the plant caught up on late ticks"
            )
    if result.recording:
        line += f"; the bag is incomplete: {result.recording}"
    return line


#: What ``graph --help`` says it does (the module's docstring is for the code's readers).
HELP = """\
The whole control loop in one process: trajectory, shaper, controller and plant (and a
recorder with --record, a live view with --live). One params file (--ros-args --params-file
FILE, a section per node and one for every node, '/**') configures every node, the same
file a single node takes.

The run ends by itself when the plant reaches duration_s, or, with duration_s = 0, when
the shaped reference is over and the plant has settled; it then prints one line: steps,
time, controller, shaper and peak effort. With --keep-running it runs until Ctrl-C: change
a gain or the shaper while it runs and move again, from another terminal:

  ros2 param set /controller kp 300
  ros2 service call /trajectory/move std_srvs/srv/Trigger

Before the first step it waits for the subscribers it has discovered (a recorder of
another process) to match. In lockstep (the default) a run takes a few seconds; with
--live, add --wait-for-client so that Foxglove sees it from the start.
"""


def _usage() -> Usage:
    shared = [spec for spec in node_parameters(NODES[0]) if spec.shared]
    parts = [
        f"parameters (--ros-args --params-file FILE with a section per node and '{WILDCARD}', "
        f"or -p node:name:=value; -p name:=value sets every node):",
        f"  every node ({WILDCARD}):",
        describe_parameters(shared, prefix="  "),
    ]
    for node in NODES:
        own = [spec for spec in node_parameters(node) if not spec.shared]
        parts += [f"  {node}:", describe_parameters(own, prefix="  ")]
    parts.append(
        "  recorder (with --record): see `recorder --help`; a 'recorder:' section sets them."
    )
    topics = tuple(topic(name) for name in messages.TOPICS)
    return Usage("graph", HELP, publishes=topics, parameters="\n".join(parts))


def _parser(usage: Usage) -> argparse.ArgumentParser:
    """The ``graph`` executable's options beside ``--ros-args``."""
    parser = make_parser(usage)
    parser.add_argument(
        "--keep-running", action="store_true", help="do not stop at the end of the run"
    )
    parser.add_argument("--record", metavar="DIR", help="record every topic to a bag in DIR")
    add_live_argument(parser)
    add_wait_argument(parser)
    realtime_knobs.add_arguments(parser)
    parser.add_argument(
        "--wait-for-recorder",
        action="store_true",
        help=f"before the first step, wait up to {RECORDER_WAIT_S:g} s for a recorder of "
        "another process, so that its bag starts at step 0",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """The ``graph`` executable: ``graph [--keep-running] [--record DIR] --ros-args ...``.

    Exit status: 0 at the end of the run, 2 for a configuration error, 130 on SIGINT and
    143 on SIGTERM (the bag, if any, is finished cleanly), 1 if it stopped otherwise.
    """
    argv = list(sys.argv if argv is None else argv)
    usage = _usage()
    try:
        options, _ = parse_command_line(argv, usage, _parser(usage))
    except SystemExit as done:  # --help (0) or an unknown argument (2)
        return int(done.code or 0)
    if options.wait_for_client is not None and options.live is None:
        return report("--wait-for-client waits for a client of the live view: add --live")
    recorder = None if options.record is None else {"output_dir": options.record}
    try:
        knobs = realtime_knobs.from_options(options)
    except ShapedControlError as error:
        return report(error)
    stop = stop_on_signals()
    with ExitStack() as stack:
        try:
            live = None if options.live is None else stack.enter_context(LiveServer(options.live))
            graph = Graph(args=argv[1:], recorder=recorder, stop=stop, live=live)
        except ShapedControlError as error:
            return report(error)
        if live is not None and options.wait_for_client is None:
            print(f"live view: {live.url} (Foxglove: Open connection)", file=sys.stderr)
        elif live is not None:
            await_client(graph.live, graph.spin_once, options.wait_for_client, stop.is_set)
        try:
            realtime_knobs.apply(knobs)
            graph.process.loop_gc = LoopGc(knobs.gc_off_loop)
            graph.process.loop_gc.start()
            result = graph.run(
                keep_running=options.keep_running, wait_for_recorder=options.wait_for_recorder
            )
        except ShapedControlError as error:
            return report(error)
        finally:
            graph.process.loop_gc.stop()
            graph.close()
    print(summary(graph, result), flush=True)
    if stop.signum is not None:
        run_s = result.steps_and_run_s[1]
        name = signal.Signals(stop.signum).name
        print(f"interrupted at t={run_s:.3f} s ({name})", file=sys.stderr)
        return 128 + stop.signum
    return 0 if result.finished or options.keep_running else 1


if __name__ == "__main__":
    sys.exit(main())
