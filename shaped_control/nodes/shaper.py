"""The shaper node: convolves /reference/raw with the input shaper into /reference/shaped.

One shaped sample per raw sample, with the raw sample's stamp. A runtime change of the
shaper (type, wn_rad_s, zeta, tolerance, order) goes through ``StreamingShaper.retarget``,
which keeps the shaped reference free of jumps. In lockstep a repeated stamp (the plant
re-sending a step) is answered with the same shaped sample, so the shaper never steps
twice for one t_k.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectory

from shaped_control.core.discrete import StreamingShaper
from shaped_control.core.parameters import NodeValues, TimeModel
from shaped_control.core.scenario import build_discrete_shaper
from shaped_control.nodes import messages
from shaped_control.nodes.diagnostics import DropCounter
from shaped_control.nodes.params import NodeParameters
from shaped_control.nodes.qos import CHAIN_QOS
from shaped_control.nodes.spin import run_node
from shaped_control.nodes.usage import node_usage, topic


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
        self._last_sample = np.zeros(3)
        self._lockstep = self.parameters.mode is TimeModel.LOCKSTEP
        if self._lockstep:
            self.set_parameters([Parameter("use_sim_time", value=True)])
        self._writer = messages.ReferenceWriter()
        self._publisher = self.create_publisher(
            JointTrajectory, messages.REFERENCE_SHAPED, CHAIN_QOS
        )
        self.create_subscription(JointTrajectory, messages.REFERENCE_RAW, self._on_raw, CHAIN_QOS)

    @property
    def duration_s(self) -> float:
        """Length of the shaper's impulse sequence (s): how much it lengthens the move."""
        return self.discrete.duration_s

    def _apply(self, values: NodeValues, changed: frozenset[str]) -> None:
        self.discrete = build_discrete_shaper(values)
        self.streaming.retarget(self.discrete)
        self.get_logger().info(f"shaper changed ({', '.join(sorted(changed))}), without a jump")

    def _on_raw(self, msg: JointTrajectory) -> None:
        sample = messages.read_reference(msg)
        if isinstance(sample, messages.Rejected):
            self.drops.drop(messages.REFERENCE_RAW, sample)
            return
        time_ns = messages.stamp_ns(msg.header.stamp)
        if time_ns == self._last_ns and self._lockstep:
            shaped = self._last_sample  # a re-sent step: answer it again, do not step
        elif time_ns <= self._last_ns:
            self.drops.drop(messages.REFERENCE_RAW, messages.Rejected.STALE)
            return
        else:
            shaped = self.streaming.step(sample)
            self._last_ns, self._last_sample = time_ns, shaped
            if self.history is not None:
                self.history.append((time_ns, float(sample[0]), float(shaped[0])))
        self._publisher.publish(self._writer.fill(time_ns, shaped))


USAGE = node_usage(
    "shaper",
    __doc__,
    publishes=[
        topic(messages.REFERENCE_SHAPED, "the shaped reference, stamped like the raw sample")
    ],
    subscribes=[topic(messages.REFERENCE_RAW)],
)


def main(args: Sequence[str] | None = None) -> int:
    """The ``shaper`` executable."""
    return run_node(ShaperNode, USAGE, args)


if __name__ == "__main__":
    sys.exit(main())
