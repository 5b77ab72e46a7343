"""Turn a recorded run back into the signals the metrics need, from the bag alone.

The truth topic carries, at each plant step, both masses and the effort the actuator
applied from then on. In lockstep every message is stamped with the sim time t_k of its
sample, so the raw and shaped references are joined to the truth on their stamps. In
realtime each node stamps with its own clock, so each truth sample takes the latest
reference stamped at or before it (the latest-value semantics of that mode). The
actuator limit comes from the run information that the graph stores in the bag (MCAP
metadata ``shaped_control``: the tighter of the controller's and the plant's), or from
the caller.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shaped_control.bag.cdr import StampedJoints, decode_joint_state, decode_joint_trajectory_point
from shaped_control.bag.reader import BagReader, TruncatedBagWarning, open_bag
from shaped_control.core.errors import BagError, require_positive
from shaped_control.core.metrics import RunSignals

#: MCAP metadata record where the graph stores its run information.
RUN_INFO = "shaped_control"
#: The topics the analysis needs and how to decode them.
_TOPICS: dict[str, Callable[[bytes], StampedJoints]] = {
    "/reference/raw": decode_joint_trajectory_point,
    "/reference/shaped": decode_joint_trajectory_point,
    "/plant/truth": decode_joint_state,  # both masses, and the effort the actuator applied
}


@dataclass(frozen=True)
class RecordedRun:
    """A bag's signals, joined on stamps, and what was learnt while reading it."""

    path: Path
    signals: RunSignals
    truncated: bool
    run_info: dict[str, object]
    dropped_samples: int  # lockstep: stamps present on some needed topics but not on all
    lockstep: bool
    planned_end_s: float | None  # when the recorded run's shaped trajectory ends, if known

    @property
    def ends_early(self) -> bool:
        """Whether the recording stops before the end of the shaped trajectory."""
        end = self.planned_end_s
        return end is not None and float(self.signals.t_s[-1]) < end - 1e-9


def run_info(reader: BagReader) -> dict[str, object]:
    """The graph's run information stored in the bag ({} if there is none)."""
    record = reader.metadata().get(RUN_INFO, {})
    info: dict[str, object] = {}
    for key, text in record.items():
        try:
            info[key] = json.loads(text)
        except json.JSONDecodeError:
            info[key] = text
    return info


def _node_values(info: dict[str, object], node: str) -> dict[str, object]:
    params = info.get("params")
    values = params.get(node) if isinstance(params, dict) else None
    return values if isinstance(values, dict) else {}


def _umax_from(info: dict[str, object]) -> float | None:
    """The tighter of the controller's and the plant's limits in the run information."""
    limits = [
        float(values["umax_n"])
        for values in (_node_values(info, "controller"), _node_values(info, "plant"))
        if "umax_n" in values
    ]
    return min(limits) if limits else None


def _planned_end_s(info: dict[str, object]) -> float | None:
    """When the shaped trajectory of the recorded run ends (s), from its run information."""
    from shaped_control.core.scenario import build_shaper, build_trajectory

    trajectory, shaper = _node_values(info, "trajectory"), _node_values(info, "shaper")
    try:
        return build_trajectory(trajectory).duration_s + build_shaper(shaper).duration_s
    except (KeyError, TypeError, ValueError):
        return None


def _series(reader: BagReader, topic: str) -> dict[int, StampedJoints]:
    decode = _TOPICS[topic]
    by_stamp: dict[int, StampedJoints] = {}
    for raw in reader.messages([topic]):
        sample = decode(raw.data)
        by_stamp[sample.stamp_ns] = sample  # a repeated stamp (a looped replay): the last wins
    return by_stamp


def _joint(sample: StampedJoints, name: str, field: str, topic: str) -> float:
    try:
        index = sample.names.index(name)
        return float(getattr(sample, field)[index])
    except (ValueError, IndexError):
        raise BagError(
            f"{topic} at stamp {sample.stamp_ns} ns has no {field} for joint {name}"
        ) from None


def _positions(series: dict[int, StampedJoints], stamps: list[int], topic: str) -> np.ndarray:
    return np.array([_joint(series[s], "m1", "position", topic) for s in stamps])


def _latest(series: dict[int, StampedJoints], at_ns: np.ndarray, topic: str) -> np.ndarray:
    """Position of m1 in the latest sample stamped at or before each time (NaN before any)."""
    stamps = np.array(sorted(series), dtype=np.int64)
    values = _positions(series, list(stamps), topic)
    index = np.searchsorted(stamps, at_ns, side="right") - 1
    return np.where(index >= 0, values[np.clip(index, 0, None)], np.nan)


def _open(path: str | Path) -> tuple[BagReader, bool]:
    """Open the bag; also say whether it was never finished."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TruncatedBagWarning)
        reader = open_bag(path)
        missing = [topic for topic in _TOPICS if topic not in reader.topics()]
    truncated = reader.truncated or any(issubclass(w.category, TruncatedBagWarning) for w in caught)
    if missing and truncated:
        raise BagError(
            f"bag {path} was cut off before it held {', '.join(missing)}: nothing to analyse"
        )
    if missing:
        raise BagError(
            f"bag {path} lacks {', '.join(missing)}: it is not a recording of the "
            "shaped_control graph (record at least " + ", ".join(_TOPICS) + ")"
        )
    return reader, truncated


def load_run(path: str | Path, umax_n: float | None = None) -> RecordedRun:
    """Read a bag and join its references to its truth samples (see the module docstring)."""
    reader, truncated = _open(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedBagWarning)
        series = {topic: _series(reader, topic) for topic in _TOPICS}
    raw, shaped, truth = (series[t] for t in _TOPICS)
    info = run_info(reader)
    lockstep = _node_values(info, "plant").get("mode", "lockstep") == "lockstep"
    if lockstep:
        stamps = sorted(set(raw) & set(shaped) & set(truth))
        last = max(truth, default=0)
        dropped = len({s for s in set(raw) | set(shaped) | set(truth) if s <= last}) - len(stamps)
        raw_pos = _positions(raw, stamps, "/reference/raw")
        shaped_pos = _positions(shaped, stamps, "/reference/shaped")
    else:
        stamps, dropped = sorted(truth), 0
        at_ns = np.array(stamps, dtype=np.int64)
        raw_pos = _latest(raw, at_ns, "/reference/raw")
        shaped_pos = _latest(shaped, at_ns, "/reference/shaped")
        known = ~(np.isnan(raw_pos) | np.isnan(shaped_pos))
        stamps = [s for s, ok in zip(stamps, known, strict=True) if ok]
        raw_pos, shaped_pos = raw_pos[known], shaped_pos[known]
    if len(stamps) < 2:
        raise BagError(
            f"bag {path} holds {len(stamps)} sample(s) with the reference, the shaped reference "
            "and the truth together: nothing to analyse"
        )
    limit = _umax_from(info) if umax_n is None else require_positive("--umax", umax_n)
    if limit is None:
        raise BagError(
            f"bag {path} does not say the actuator limit (no {RUN_INFO} run information): "
            "give it with --umax"
        )
    origin = stamps[0]
    signals = RunSignals(
        t_s=(np.array(stamps, dtype=np.int64) - origin) / 1e9,
        raw_pos=raw_pos,
        shaped_pos=shaped_pos,
        x1=np.array([_joint(truth[s], "m1", "position", "/plant/truth") for s in stamps]),
        x2=np.array([_joint(truth[s], "m2", "position", "/plant/truth") for s in stamps]),
        effort_n=np.array([_joint(truth[s], "m1", "effort", "/plant/truth") for s in stamps]),
        umax_n=limit,
    )
    return RecordedRun(
        path=Path(path),
        signals=signals,
        truncated=truncated,
        run_info=info,
        dropped_samples=dropped,
        lockstep=lockstep,
        planned_end_s=_planned_end_s(info),
    )
