"""No stamp, however wrong, runs the plant away, freezes a node or deadlocks the lockstep.

Each test injects hostile messages into a real composed graph (or next to a real node)
over DDS: stamps from the future, from 1970, off the step grid, a /clock that jumps, a
flood of NaN, a shaper killed and restarted mid-run.
"""

from __future__ import annotations

import itertools
import signal
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np
import pytest
import rclpy
from node_helpers import SHORT_TRAJECTORY, WAIT_S, offline
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.context import Context
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from shaped_control.nodes.controller import ControllerNode
from shaped_control.nodes.graph import Graph
from shaped_control.nodes.messages import set_stamp
from shaped_control.nodes.params import values_as_overrides
from shaped_control.nodes.plant import PlantNode
from shaped_control.nodes.qos import CHAIN_QOS
from shaped_control.nodes.shaper import ShaperNode
from shaped_control.nodes.spin import make_executor

pytestmark = [pytest.mark.ros, pytest.mark.slow]

MS = 1_000_000
S = 1_000_000_000


def measured(stamp_ns: int, x1: float, v1: float = 0.0) -> JointState:
    msg = JointState(name=["m1"], position=[x1], velocity=[v1])
    set_stamp(msg.header.stamp, stamp_ns)
    return msg


def effort(stamp_ns: int, force_n: float) -> JointState:
    msg = JointState(name=["m1"], effort=[force_n])
    set_stamp(msg.header.stamp, stamp_ns)
    return msg


def reference(stamp_ns: int, position: float) -> JointTrajectory:
    msg = JointTrajectory(joint_names=["m1"])
    msg.points = [JointTrajectoryPoint(positions=[position], velocities=[0.0], accelerations=[0.0])]
    set_stamp(msg.header.stamp, stamp_ns)
    return msg


def clock(stamp_ns: int) -> Clock:
    msg = Clock()
    set_stamp(msg.clock, stamp_ns)
    return msg


class Injector(Node):
    """Publishes on the loop's inputs; ``at(step, action)`` runs once at that step."""

    def __init__(self, graph: Graph, *, publish: bool = True) -> None:
        super().__init__("injector", context=graph.context)
        self.graph = graph
        topics = (
            ("/plant/effort", JointState),
            ("/plant/measured", JointState),
            ("/reference/shaped", JointTrajectory),
            ("/reference/raw", JointTrajectory),
            ("/clock", Clock),
        )
        self.pub = {
            topic: self.create_publisher(kind, topic, CHAIN_QOS)
            for topic, kind in (topics if publish else ())
        }
        self.actions: list[tuple[int, Callable[[Injector], None]]] = []
        self.flood: JointState | None = None  # published 4 times a tick while set
        self.flooded = 0  # how many times it was published
        self.create_timer(0.002, self._tick)

    def at(self, step: int, action: Callable[[Injector], None]) -> None:
        self.actions.append((step, action))

    def _tick(self) -> None:
        steps = self.graph.plant.step_index
        due = [(s, a) for s, a in self.actions if s <= steps]
        self.actions = [(s, a) for s, a in self.actions if s > steps]
        for _, action in due:
            action(self)
        if self.flood is not None:
            set_stamp(self.flood.header.stamp, self.get_clock().now().nanoseconds)
            for _ in range(4):  # every 2 ms: 2,000 messages a second
                self.pub["/plant/measured"].publish(self.flood)
            self.flooded += 4


def _drop(node: Node, key: str) -> int:
    return node.drops.by_topic().get(key, 0)


def test_lockstep_refuses_off_step_and_early_messages_and_still_equals_offline(capfd):
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 2.0}}
    expected = offline(None, values)
    with Graph(values=values) as graph:
        injector = Injector(graph)
        graph.process.add(injector)

        def hostile(inj: Injector) -> None:
            now = graph.plant.time_ns
            for lead in (1, 5 * MS + 1, 5 * MS, 1000 * S):  # off the grid, and steps ahead
                inj.pub["/plant/measured"].publish(measured(now + lead, -10.0))
                inj.pub["/reference/shaped"].publish(reference(now + lead, 5.0))
                inj.pub["/reference/raw"].publish(reference(now + lead, 5.0))
                inj.pub["/clock"].publish(clock(now + lead))
            inj.pub["/plant/effort"].publish(effort(now + 5 * MS, 75.0))
            inj.pub["/plant/effort"].publish(effort(now + 1, 75.0))

        injector.at(300, hostile)
        injector.at(900, hostile)
        result = graph.run(wall_timeout_s=WAIT_S)
        controller, shaper, plant = graph.controller, graph.shaper, graph.plant
        trajectory = graph.trajectory
    capfd.readouterr()

    assert result.finished  # no deadlock
    np.testing.assert_allclose(result.x1, expected.x1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.effort_n, expected.effort_n, rtol=0, atol=1e-9)
    assert _drop(controller, "dropped_off_step /plant/measured") == 4
    assert _drop(controller, "dropped_ahead /plant/measured") == 4
    assert _drop(controller, "dropped_off_step /reference/shaped") == 4
    assert _drop(shaper, "dropped_ahead /reference/raw") == 4
    assert _drop(trajectory, "dropped_off_step /clock") == 4
    assert _drop(plant, "dropped_ahead /plant/effort") == 2
    assert _drop(plant, "dropped_off_step /plant/effort") == 2


def test_lockstep_shaper_restarted_mid_run_resumes_without_a_jump(capfd):
    """The new shaper rebuilds its history from the trajectory's kept samples: no jump."""
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 2.0}}
    expected = offline(None, values)
    with Graph(values=values) as graph:
        injector = Injector(graph, publish=False)  # a volatile raw publisher: no history
        graph.process.add(injector)
        restarted: list[ShaperNode] = []
        killed: list[ShaperNode] = []

        def restart(_: Injector) -> None:
            old = graph.shaper
            graph.process.executor.remove_node(old)  # it never runs again
            killed.append(old)  # destroyed after the run: events may still be queued
            new = ShaperNode(context=graph.context, record_history=True)
            new.history = old.history  # the graph's metrics read the shaper's history
            graph.shaper = new
            graph.process.add(new)
            restarted.append(new)

        injector.at(400, restart)  # during the ramp: raw and shaped differ there
        result = graph.run(wall_timeout_s=WAIT_S)
        for old in killed:
            old.destroy_node()
    capfd.readouterr()

    assert restarted and result.finished
    # the plant waited for the new shaper (step_timeout_s) but the run is the same run
    np.testing.assert_allclose(result.x1, expected.x1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.shaped_pos, expected.shaped[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.effort_n, expected.effort_n, rtol=0, atol=1e-9)


REALTIME = {
    "/**": {"mode": "realtime", "control_period_s": 0.005},
    "trajectory": {**SHORT_TRAJECTORY, "start_delay_s": 0.0, "wait_s": 2.0},
    "plant": {"duration_s": 3.0},
}


#: |x1 - 1 m| over the wait: 0.063 m at most in a clean realtime run on an idle machine;
#: a frozen or starved loop is off by about 1 m, a runaway by metres. Between the two, so
#: that a loaded machine's late ticks (more lag in the loop) cannot break it.
TRACKING_BOUND_M = 0.3


def tracking_error(result) -> float:
    """Largest |x1 - 1 m| over the wait at the target (1.3 s to 2.4 s into the run)."""
    elapsed = result.t_s - result.t_s[0]
    waiting = (elapsed > 1.3) & (elapsed < 2.4)
    return float(np.abs(result.x1[waiting] - 1.0).max())


def test_realtime_future_and_ancient_stamps_are_refused_and_control_goes_on(capfd):
    with Graph(values=REALTIME) as graph:
        injector = Injector(graph)
        graph.process.add(injector)

        def hostile(inj: Injector) -> None:
            now = inj.get_clock().now().nanoseconds
            inj.pub["/plant/measured"].publish(measured(now + 1_000_000 * S, -10.0))
            inj.pub["/reference/shaped"].publish(reference(now + 1_000_000 * S, 5.0))
            inj.pub["/plant/effort"].publish(effort(now + 1_000_000 * S, 75.0))
            inj.pub["/plant/effort"].publish(effort(1, 75.0))  # 1970
            inj.pub["/plant/measured"].publish(measured(1, -10.0))
            inj.pub["/plant/measured"].publish(measured(now, 1.7e308, -1.7e308))

        injector.at(100, hostile)
        result = graph.run(wall_timeout_s=WAIT_S)
        controller, plant = graph.controller, graph.plant
    capfd.readouterr()

    assert result.finished
    assert _drop(controller, "dropped_ahead /plant/measured") == 1
    assert _drop(controller, "dropped_ahead /reference/shaped") == 1
    assert _drop(controller, "dropped_stale /plant/measured") >= 1
    assert _drop(controller, "dropped_out_of_range /plant/measured") == 1
    assert _drop(plant, "dropped_ahead /plant/effort") == 1
    assert _drop(plant, "dropped_stale /plant/effort") >= 1
    # control went on: m1 reached the 1 m target and held it (the tester saw 27.8 m)
    assert np.abs(result.x1).max() < 1.2
    assert tracking_error(result) < TRACKING_BOUND_M
    # a few stale ticks where a loaded machine stalled the executor beyond timeout_s; a
    # controller deafened by the hostile stamps would command zero on most of its ticks
    assert controller.zero_effort_steps < 0.1 * controller.steps


def test_realtime_nan_flood_is_dropped_cheaply_and_control_holds(capfd):
    with Graph(values=REALTIME) as graph:
        injector = Injector(graph)
        graph.process.add(injector)
        nan = JointState(name=["m1"], position=[float("nan")], velocity=[0.0])

        def start(inj: Injector) -> None:
            inj.flood = nan

        def stop(inj: Injector) -> None:
            inj.flood = None

        injector.at(20, start)
        injector.at(500, stop)
        result = graph.run(wall_timeout_s=WAIT_S)
        controller = graph.controller
    capfd.readouterr()

    assert result.finished
    # how many came depends on how often a loaded machine let the injector tick: the drops
    # are counted against what it sent (a few may be lost in a full queue, never accepted)
    dropped = _drop(controller, "dropped_non_finite /plant/measured")
    assert injector.flooded >= 100 and 0.5 * injector.flooded < dropped <= injector.flooded
    assert np.abs(result.x1).max() < 1.2  # the tester saw 12.5 m
    assert tracking_error(result) < TRACKING_BOUND_M


class ClockDriver(Node):
    """Drives nodes on sim time: /clock every 5 ms (a test makes it jump) and an input.

    ``feeds``: "effort" (1 N, for a plant alone) or "reference" (1 m, for a controller).
    """

    def __init__(self, context: Context, feeds: str = "effort") -> None:
        super().__init__("clock_driver", context=context)
        self.time_ns = 100 * S
        self.feeds = feeds
        self.clock = self.create_publisher(Clock, "/clock", 10)
        self.effort = self.create_publisher(JointState, "/plant/effort", CHAIN_QOS)
        self.shaped = self.create_publisher(JointTrajectory, "/reference/shaped", CHAIN_QOS)
        self.states: list[tuple[int, int]] = []  # (the driver's time, stamp) of each state
        self.create_subscription(JointState, "/plant/measured", self._on_state, CHAIN_QOS)
        # wall-paced: the node shares the plant's arguments, so its own clock is sim time
        self.create_timer(0.005, self._tick, clock=RosClock(clock_type=ClockType.STEADY_TIME))

    def _tick(self) -> None:
        self.time_ns += 5 * MS
        self.clock.publish(clock(self.time_ns))
        if self.feeds == "effort":
            self.effort.publish(effort(self.time_ns, 1.0))
        else:
            self.shaped.publish(reference(self.time_ns, 1.0))

    def _on_state(self, msg: JointState) -> None:
        stamp = msg.header.stamp.sec * S + msg.header.stamp.nanosec
        self.states.append((self.time_ns, stamp))


SIM_TIME_REALTIME = [
    "--ros-args", "-p", "mode:=realtime", "-p", "control_period_s:=0.005",
    "-p", "use_sim_time:=true", "-p", "duration_s:=0.0",
]  # fmt: skip


def spinner(executor, driver: ClockDriver) -> Callable[[float], None]:
    """Spin until the driver's /clock has gone ``seconds`` on: counted in its ticks, so a
    loaded machine gives the nodes the same sim time, only later (a hang fails at WAIT_S).
    """

    def spin(seconds: float) -> None:
        until_ns = driver.time_ns + round(seconds * S)
        deadline = time.monotonic() + WAIT_S
        while driver.time_ns < until_ns:
            assert time.monotonic() < deadline, "the clock driver stopped ticking"
            executor.spin_once(timeout_sec=0.005)

    return spin


@pytest.mark.parametrize("jump_s", [1e6, -9.0], ids=["forward_1e6_s", "backward"])
def test_realtime_plant_survives_a_clock_jump(capfd, jump_s):
    """The tester saw a 1e6 s jump hang the plant at 100 % CPU, deaf to SIGINT."""
    context = Context()
    rclpy.init(args=["plant", *SIM_TIME_REALTIME], context=context)
    plant = PlantNode(context=context)
    driver = ClockDriver(context)
    executor = make_executor(context)
    executor.add_node(plant)
    executor.add_node(driver)
    spin = spinner(executor, driver)
    try:
        spin(1.5)
        before = len(driver.states)
        driver.time_ns += round(jump_s * S)
        jumped_ns = driver.time_ns
        spin(1.5)
        # the states that came 0.2 s of the new time after the jump (older ones in flight)
        after = [(w, t) for w, t in driver.states if w > jumped_ns + 200 * MS]
    finally:
        executor.shutdown()
        plant.destroy_node()
        driver.destroy_node()
        rclpy.try_shutdown(context=context)
    out = capfd.readouterr()

    assert before > 20
    assert len(after) > 20  # still ticking after the jump
    assert all(abs(t - w) < S for w, t in after)  # on the new time (within the lag in flight)
    assert plant.step_index < 10_000  # the jump was not integrated period by period
    assert "the clock jumped by" in out.err + out.out


def test_realtime_loop_on_sim_time_survives_a_clock_that_wraps_back(capfd):
    """``replay --loop``: /clock goes back 9 s; the tester saw x1 run to 21.7 m."""
    context = Context()
    rclpy.init(args=["loop", *SIM_TIME_REALTIME], context=context)
    controller = ControllerNode(context=context)
    plant = PlantNode(context=context)
    driver = ClockDriver(context, feeds="reference")
    executor = make_executor(context)
    for node in (controller, plant, driver):
        executor.add_node(node)
    spin = spinner(executor, driver)
    positions: list[float] = []
    try:
        for _ in range(3):
            spin(2.0)
            positions.append(float(plant.state[0]))
            driver.time_ns -= 9 * S  # the replay loops
        spin(2.0)
        positions.append(float(plant.state[0]))
        steps = controller.steps
    finally:
        executor.shutdown()
        for node in (controller, plant, driver):
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    out = capfd.readouterr()

    assert steps > 400  # control resumed after every wrap
    assert all(abs(x - 1.0) < 0.15 for x in positions), positions
    assert (out.err + out.out).count("the clock jumped by -8.99") >= 6  # controller, plant


def _wraps(history: list[tuple[int, ...]]) -> int:
    """How often the plant's time went back between its rows (each loop of a replay)."""
    return sum(b[0] < a[0] for a, b in itertools.pairwise(history))


def test_readme_replay_recipe_with_loop_never_runs_the_plant_away(tmp_path, capfd):
    """The README's replay recipe, looped: /clock wraps back each loop (x1 ran to 21.7 m)."""
    # the whole move, at rest at both ends: each loop starts where the last one ended
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 3.5}}
    with Graph(values=values, recorder={"output_dir": str(tmp_path), "run_name": "bag"}) as graph:
        assert graph.run(wall_timeout_s=WAIT_S).finished
    context = Context()
    rclpy.init(args=["loop", *SIM_TIME_REALTIME], context=context)
    smc = values_as_overrides({"type": "smc", "smc_lambda": 100.0})  # as in the README
    controller = ControllerNode(context=context, parameter_overrides=smc)
    plant = PlantNode(context=context, record_history=True)
    executor = make_executor(context)
    for node in (controller, plant):
        executor.add_node(node)
    replay = subprocess.Popen(
        [sys.executable, "-m", "shaped_control", "replay", str(tmp_path / "bag"), "--topics",
         "/clock", "/reference/shaped", "--loop", "--rate", "0.5", "--wait-for-subscribers", "120"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        # at half speed, until the plant has stepped through two wraps of the 3.5 s bag:
        # counted in its steps, however long a loaded machine takes (a hang fails at WAIT_S)
        deadline = time.monotonic() + WAIT_S
        while replay.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
            if len(plant.history) > 1500 and _wraps(plant.history) >= 2:
                break
        looping = replay.poll() is None
    finally:
        replay.send_signal(signal.SIGINT)
        output = replay.communicate(timeout=WAIT_S)[0]
        executor.shutdown()
        for node in (controller, plant):
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    out = capfd.readouterr()

    assert looping, output
    history = np.array(plant.history)
    assert len(history) > 1500
    steps_s = np.diff(history[:, 0]) / 1e9
    wraps = int((steps_s < 0).sum())
    assert wraps >= 2  # the clock went back at each loop
    # no wrap was integrated: the plant steps at most step_timeout_s (1 s) forward
    assert steps_s.max() <= 1.0
    # x1 of a 1 m move (it ran to 21.7 m). The paper's SMC has no position term at rest
    # (K = F + eta, F ~ 0 with every velocity zero): a ramp whose inputs a loaded machine
    # delivered stale (zero effort) leaves an offset it never corrects, at most the move
    # per loop; a runaway of the physics goes far beyond
    assert np.abs(history[:, 1]).max() < 1.2 + 1.0 * wraps
    assert np.abs(history[:, 5]).max() <= 75.0
    assert "the clock jumped by -" in out.err + out.out
