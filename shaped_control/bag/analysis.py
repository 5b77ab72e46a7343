"""Turn a recorded run back into the signals the metrics need, from the bag alone.

The graph stamps every message with the sim time of the sample it describes, so samples
are joined on their stamps: the raw and shaped references at t_k, the truth state at t_k,
and the effort stamped t_k (the answer to the state at t_k). The actuator limit comes from
the run information that the graph stores in the bag (MCAP metadata ``shaped_control``),
or from the caller.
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
from shaped_control.core.errors import BagError
from shaped_control.core.metrics import RunSignals

#: MCAP metadata record where the graph stores its run information.
RUN_INFO = "shaped_control"
#: The topics the analysis needs and how to decode them.
_TOPICS: dict[str, Callable[[bytes], StampedJoints]] = {
    "/reference/raw": decode_joint_trajectory_point,
    "/reference/shaped": decode_joint_trajectory_point,
    "/plant/truth": decode_joint_state,
    "/plant/effort": decode_joint_state,
}


@dataclass(frozen=True)
class RecordedRun:
    """A bag's signals, joined on stamps, and what was learnt while reading it."""

    path: Path
    signals: RunSignals
    truncated: bool
    run_info: dict[str, object]
    dropped_samples: int  # stamps present on some needed topics but not on all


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


def _umax_from(info: dict[str, object]) -> float | None:
    params = info.get("params")
    if isinstance(params, dict):
        controller = params.get("controller")
        if isinstance(controller, dict) and "umax_n" in controller:
            return float(controller["umax_n"])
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


def load_run(path: str | Path, umax_n: float | None = None) -> RecordedRun:
    """Read a bag and join its reference, truth and effort samples on their stamps."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TruncatedBagWarning)
        reader = open_bag(path)
        missing = [topic for topic in _TOPICS if topic not in reader.topics()]
        if missing:
            raise BagError(
                f"bag {path} lacks {', '.join(missing)}: it is not a recording of the "
                "shaped_control graph (record at least /reference/raw, /reference/shaped, "
                "/plant/truth and /plant/effort)"
            )
        series = {topic: _series(reader, topic) for topic in _TOPICS}
    truncated = reader.truncated or any(issubclass(w.category, TruncatedBagWarning) for w in caught)
    stamps = sorted(set.intersection(*(set(s) for s in series.values())))
    if len(stamps) < 2:
        raise BagError(f"bag {path} holds fewer than two complete samples: nothing to analyse")
    union = set.union(*(set(s) for s in series.values()))
    raw, shaped = series["/reference/raw"], series["/reference/shaped"]
    truth, effort = series["/plant/truth"], series["/plant/effort"]
    info = run_info(reader)
    limit = umax_n if umax_n is not None else _umax_from(info)
    if limit is None:
        raise BagError(
            f"bag {path} does not say the actuator limit (no {RUN_INFO} run information): "
            "give it with --umax"
        )
    signals = RunSignals(
        t_s=np.array(stamps, dtype=float) / 1e9,
        raw_pos=np.array([_joint(raw[s], "m1", "position", "/reference/raw") for s in stamps]),
        shaped_pos=np.array(
            [_joint(shaped[s], "m1", "position", "/reference/shaped") for s in stamps]
        ),
        x1=np.array([_joint(truth[s], "m1", "position", "/plant/truth") for s in stamps]),
        x2=np.array([_joint(truth[s], "m2", "position", "/plant/truth") for s in stamps]),
        effort_n=np.array([_joint(effort[s], "m1", "effort", "/plant/effort") for s in stamps]),
        umax_n=limit,
    )
    return RecordedRun(
        path=Path(path),
        signals=signals,
        truncated=truncated,
        run_info=info,
        dropped_samples=len(union) - len(stamps),
    )
