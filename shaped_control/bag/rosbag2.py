"""What rosbag2 fixes for a bag, shared by the reader and the writer, with no ROS import.

The MCAP metadata record that carries the bag's metadata (``rosbag2`` /
``serialized_metadata``), the QoS profiles each channel records its publishers offered
(``offered_qos_profiles``, version 9 YAML), and the rule for the QoS that meets a set of
offered profiles, as plain data: the recorder's subscriptions and replay's publishers
follow it, and ``nodes.qos`` turns it into an rclpy profile.

A subscription (the recorder) or a publisher that stands in for the original ones (replay)
is reliable only if every original publisher offered reliable, and transient-local only if
every one offered it; otherwise a reliable or latched endpoint would not match them all.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import NamedTuple

import yaml

from shaped_control.core.errors import BagError
from shaped_control.wire import NS_PER_S

__all__ = [
    "ROSBAG2_RECORD",
    "SERIALIZED_METADATA",
    "EndpointQos",
    "OfferedQos",
    "matching_qos",
    "qos_from_yaml",
    "qos_to_yaml",
]

INFINITE_NS = 2**63 - 1  # RMW_DURATION_INFINITE
ROSBAG2_RECORD = "rosbag2"  # the MCAP metadata record rosbag2's MCAP plugin owns
SERIALIZED_METADATA = "serialized_metadata"  # its one key: the bag metadata as YAML


@dataclass(frozen=True)
class OfferedQos:
    """One publisher's offered QoS as rosbag2 records it; policy names in lower case."""

    history: str = "unknown"
    depth: int = 0
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def to_dict(self) -> dict[str, object]:
        """Return the rosbag2 (version 9) mapping, durations as ``{sec, nsec}``."""
        out: dict[str, object] = {}
        for key, value in asdict(self).items():
            if key.endswith("_ns"):
                sec, nsec = divmod(int(value), NS_PER_S)
                out[key[:-3]] = {"sec": sec, "nsec": nsec}
            else:
                out[key] = value
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> OfferedQos:
        """Build from a rosbag2 version 9 mapping; missing keys take the defaults."""
        values: dict[str, object] = {}
        for key, default in asdict(cls()).items():
            raw = data.get(key.removesuffix("_ns"), default)
            if isinstance(raw, Mapping):
                raw = int(raw["sec"]) * NS_PER_S + int(raw["nsec"])
            values[key] = str(raw).lower() if isinstance(default, str) else type(default)(raw)
        return cls(**values)  # type: ignore[arg-type]


def qos_to_yaml(profiles: Sequence[OfferedQos]) -> str:
    """Return the ``offered_qos_profiles`` YAML text that rosbag2 stores per channel."""
    if not profiles:
        return "[]"
    return yaml.safe_dump([p.to_dict() for p in profiles], sort_keys=False).strip()


def qos_from_yaml(text: str) -> tuple[OfferedQos, ...]:
    """Parse ``offered_qos_profiles`` YAML text; an empty text gives no profiles."""
    try:
        items = yaml.safe_load(text) if text.strip() else []
        return tuple(OfferedQos.from_dict(item) for item in items or [])
    except (yaml.YAMLError, TypeError, ValueError, AttributeError) as exc:
        raise BagError(f"offered_qos_profiles is not valid rosbag2 QoS YAML: {exc}") from None


class EndpointQos(NamedTuple):
    """The QoS of one endpoint, as plain data; policy names as rclpy's short keys."""

    history: str  # "keep_last" or "keep_all"
    depth: int
    reliability: str  # "reliable" or "best_effort"
    durability: str  # "transient_local" or "volatile"


def matching_qos(
    offered: Sequence[OfferedQos], depth: int, *, keep_all_if_reliable: bool = False
) -> EndpointQos:
    """Keep-last ``depth``; reliable if all ``offered`` are (or none is known), latched if all.

    ``keep_all_if_reliable`` (the recorder): a reliable keep-last reader overwrites what its
    executor has not taken yet, silently; keep-all instead holds them and lets the reliable
    protocol slow the publisher, whose own depth then bounds the loss (which DDS reports
    as lost messages).
    """
    reliable = all(q.reliability == "reliable" for q in offered)
    latched = bool(offered) and all(q.durability == "transient_local" for q in offered)
    return EndpointQos(
        history="keep_all" if reliable and keep_all_if_reliable else "keep_last",
        depth=depth,
        reliability="reliable" if reliable else "best_effort",
        durability="transient_local" if latched else "volatile",
    )
