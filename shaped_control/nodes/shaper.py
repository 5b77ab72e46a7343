"""The shaper node: convolves /reference/raw with the input shaper into /reference/shaped.

One shaped sample per raw sample, with the raw sample's stamp. A multi-mode design
(``extra_modes_wn_rad_s`` and ``extra_modes_zeta``: further modes, each shaped with the same
type and convolved with the primary design) is built by ``scenario.build_shaper`` like a
single one. A runtime change of the shaper (type, wn_rad_s, zeta, tolerance, order, the
extra modes, which change together) keeps the shaped reference free of jumps. In
lockstep a repeated stamp (the plant re-sending a step) is answered with the same shaped
sample, so the shaper never steps twice for one t_k; the step gate (core/freshness)
refuses any other stamp but the next step. Realtime: a raw sample is taken while fresh on
the node's clock (at most 1 s old, one control period ahead) and newer than the last.

A restarted shaper resumes without a jump: the trajectory keeps its last 10 s of samples
for late joiners (transient-local), and the shaper, which
subscribes once it has discovered the publishers (with their durability), rebuilds its
history from them before it answers the current step. The samples of that history were
used by the loop already: it publishes none of them (its rebuilt values may differ from
those the loop used, when the kept samples do not reach back to t = 0). A lockstep shaper
whose first sample is not t = 0 has joined a running loop: it publishes from the step the
plant re-sends (``step_timeout_s``), which the trajectory answers again. Its gate follows
that history only once it persists (a lone stray sample before step 0 is refused), and the
samples it took to tell are kept and taken first.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from shaped_control.core.discrete import StreamingShaper
from shaped_control.core.freshness import RESYNC_AFTER, StampVerdict, StepGate, Window
from shaped_control.core.parameters import NodeValues, TimeModel
from shaped_control.core.scenario import build_discrete_shaper, period_ns
from shaped_control.nodes import diagnostics, messages
from shaped_control.nodes.diagnostics import DropCounter
from shaped_control.nodes.params import NodeParameters
from shaped_control.nodes.qos import CHAIN_QOS, DIAGNOSTICS_QOS, RAW_HISTORY_QOS
from shaped_control.nodes.spin import run_node
from shaped_control.nodes.usage import node_usage, topic

#: Realtime: a raw sample older than this on the node's clock is stale (s).
REALTIME_MAX_AGE_S = 1.0
#: Wall-clock period of the diagnostics (s).
DIAGNOSTICS_PERIOD_S = 1.0
#: Wall-clock period (s) at which the shaper looks for the raw reference's publishers.
DISCOVERY_PERIOD_S = 0.02


class ShaperNode(Node):
    """Streams the raw reference through the configured shaper.

    ``record_history``: keep (t_k, raw position, shaped position) of every sample in
    ``history`` (the composed graph computes its live metrics from it).
    """

    def __init__(
        self, node_name: str = "shaper", *, record_history: bool = False, **kwargs: Any
    ) -> None:
        super().__init__(node_name, **kwargs)
        self.parameters = NodeParameters(self, "shaper", build_discrete_shaper, self._apply)
        self.discrete = build_discrete_shaper(self.parameters.values)
        # rates=True: through a runtime change the shaped velocity stays the rate of the
        # shaped position (the position never jumps; see StreamingShaper)
        self.streaming = StreamingShaper(self.discrete, rates=True)
        self.history: list[tuple[int, float, float]] | None = [] if record_history else None
        self.drops = DropCounter(self.get_logger())
        self._last_ns = -1
        self.steps = 0
        self._last_sample: tuple[float, ...] = (0.0, 0.0, 0.0)
        #: Lockstep: rebuilding the history of a running loop (nothing published yet);
        #: None until the first sample says whether the shaper joined at t = 0.
        self.rebuilding: bool | None = None
        #: Samples taken into the history but not published (their steps were used).
        self.withheld = 0
        self._last_raw = 0.0  # raw position of the last sample taken while rebuilding
        #: Lockstep, before the first step: the last samples the gate refused (see _judge_step).
        self._held: list[tuple[int, tuple[float, ...]]] = []
        # lockstep: the stamps are the time; the node's clock is unused
        self._lockstep = self.parameters.mode is TimeModel.LOCKSTEP
        self._gate = StepGate(period_ns(self.parameters.values["control_period_s"]))
        self._window = Window(round(REALTIME_MAX_AGE_S * messages.NS_PER_S), self._gate.period_ns)
        self._writer = messages.ReferenceWriter()
        self._publisher = self.create_publisher(
            JointTrajectory, messages.REFERENCE_SHAPED, CHAIN_QOS
        )
        self._send = messages.raw_publish(self._publisher)
        self._fill = self._writer.fill
        self._diagnostics_pub = self.create_publisher(
            DiagnosticArray, messages.DIAGNOSTICS, DIAGNOSTICS_QOS
        )
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self._discovery = self.create_timer(DISCOVERY_PERIOD_S, self._subscribe, clock=steady)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics, clock=steady)

    def _subscribe(self) -> None:
        """Subscribe to the raw reference once a publisher is known, with its durability."""
        offered = self.get_publishers_info_by_topic(messages.REFERENCE_RAW)
        if not offered:
            return
        latched = all(
            info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for info in offered
        )
        qos = RAW_HISTORY_QOS if latched else CHAIN_QOS
        self.create_subscription(
            JointTrajectory, messages.REFERENCE_RAW, self._on_raw, qos, raw=True
        )
        self._discovery.cancel()
        self.destroy_timer(self._discovery)

    @property
    def duration_s(self) -> float:
        """Length of the shaper's impulse sequence (s): how much it lengthens the move."""
        return self.discrete.duration_s

    def _apply(self, values: NodeValues, changed: frozenset[str]) -> None:
        self.discrete = build_discrete_shaper(values)
        self.streaming.retarget(self.discrete)
        self.get_logger().info(f"shaper changed ({', '.join(sorted(changed))}), without a jump")

    def _on_raw(self, data: bytes) -> None:
        read = messages.read_reference(data)
        if isinstance(read, messages.MessageFault):
            self.drops.drop(messages.REFERENCE_RAW, read)
            return
        time_ns, sample = read
        if self._lockstep:
            verdict = self._judge_step(time_ns, sample)
        else:
            kept = self._last_ns if self._last_ns >= 0 else None
            verdict = self._window.admit(time_ns, kept, self.get_clock().now().nanoseconds)
        if not verdict.accepted:
            self.drops.drop(messages.REFERENCE_RAW, verdict)
            return
        self._take(time_ns, sample, verdict)

    def _judge_step(self, time_ns: int, sample: tuple[float, ...]) -> StampVerdict:
        """Lockstep: the gate's verdict; before the first step, a refused sample is held.

        Before step 0 the gate takes another step only once a stream of them persists
        (core/freshness: a stray is refused); the samples it took to follow the stream
        (a history handed to a late joiner) are then taken first, so none is lost.
        """
        starting = self._gate.current_ns is None
        verdict = self._gate.judge(time_ns)
        if not starting:
            return verdict
        if verdict is StampVerdict.RESYNC:
            for held_ns, held in self._held:
                self._take(held_ns, held, StampVerdict.FRESH)
        if verdict in (StampVerdict.AHEAD, StampVerdict.STALE):  # the gate's refused run
            self._held = [*self._held, (time_ns, sample)][-(RESYNC_AFTER - 1) :]
        elif verdict.accepted:
            self._held = []
        return verdict

    def _take(self, time_ns: int, sample: tuple[float, ...], verdict: StampVerdict) -> None:
        """Step (or answer a re-send, or rebuild the history) with an accepted sample."""
        # rebuilding is False from the run's first sample on: no call, once a step
        if self._lockstep and self.rebuilding is not False and self._joining(time_ns, verdict):
            shaped = self.streaming.step(sample)  # a step the loop used already: history only
            self._last_ns, self._last_sample, self._last_raw = time_ns, shaped, sample[0]
            self.withheld += 1
            return
        if verdict is StampVerdict.REPEAT:
            shaped = self._last_sample  # a re-sent step: answer it again, do not step
        else:
            if verdict is StampVerdict.RESYNC:
                self._resynchronise(time_ns)
            shaped = self.streaming.step(sample)
            self._last_ns, self._last_sample = time_ns, shaped
            if self.history is not None:
                self.history.append((time_ns, sample[0], shaped[0]))
        self.steps += 1
        self._send(self._fill(time_ns, shaped))

    def _joining(self, time_ns: int, verdict: StampVerdict) -> bool:
        """Lockstep: whether this sample rebuilds the history of a running loop (see above).

        The first sample decides: t = 0 is a run's start; a later one, a loop already
        running. Rebuilding ends with the first re-sent step (the step the loop waits for).
        """
        if self.rebuilding is None:
            self.rebuilding = time_ns > 0
            if self.rebuilding:
                self.get_logger().info(
                    f"lockstep: joined a running loop at t={time_ns / messages.NS_PER_S:.6f} s: "
                    "rebuilding the history from the kept samples, publishing none of them; "
                    "answering from the step the plant re-sends"
                )
        elif self.rebuilding and verdict is StampVerdict.REPEAT:
            self.rebuilding = False  # the step the loop waits for: answered, and kept
            if self.history is not None:
                self.history.append((time_ns, self._last_raw, self._last_sample[0]))
        return self.rebuilding

    def _resynchronise(self, time_ns: int) -> None:
        """Lockstep: the raw reference's time moved; the history restarts at its sample."""
        self.get_logger().warn(
            f"lockstep: the raw reference moved to t={time_ns / messages.NS_PER_S:.6f} s, "
            "away from the current step: the history restarts from its sample"
        )
        self.streaming.reset()

    def publish_diagnostics(self) -> None:
        """Publish the shaper's status on /diagnostics: its design, steps and drops."""
        if self.drops.new_since_status():
            level, message = diagnostics.WARN, "messages dropped"
        else:
            level = diagnostics.OK
            message = "shaping" if self.steps else "waiting for " + messages.REFERENCE_RAW
        values = {
            "mode": self.parameters.values["mode"],
            "type": self.parameters.values["type"],
            "extra_modes": len(self.parameters.values["extra_modes_wn_rad_s"]),
            "impulses": int(self.discrete.amplitudes.size),
            "duration_s": self.duration_s,
            "switching": self.streaming.switching,
            "steps": self.steps,
            **self.drops.by_reason(),
            **self.drops.by_topic(),
        }
        stamp = self._last_ns if self._lockstep else None
        diagnostics.publish(self, self._diagnostics_pub, level, message, values, stamp_ns=stamp)


USAGE = node_usage(
    "shaper",
    __doc__,
    publishes=[
        topic(messages.REFERENCE_SHAPED, "the shaped reference, stamped like the raw sample"),
        topic(messages.DIAGNOSTICS),
    ],
    subscribes=[topic(messages.REFERENCE_RAW)],
)


def main(args: Sequence[str] | None = None) -> int:
    """The ``shaper`` executable."""
    return run_node(ShaperNode, USAGE, args)


if __name__ == "__main__":
    sys.exit(main())
