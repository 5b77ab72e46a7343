"""Turn a recorded run back into the signals the metrics need, from the bag alone.

The truth topic carries, at each plant step, both masses and the effort the actuator
applied from then on. The run's Scenario is rebuilt from the run information stored in
the bag (MCAP metadata ``wire.RUN_INFO``: every loop node's parameters, written by the
graph or collected by a standalone recorder); it says the time model, the effective
actuator limit and when the shaped trajectory ends. In lockstep every message is stamped
with the sim time t_k of its sample, so the raw and shaped references are joined to the
truth on their stamps. In realtime each node stamps with its own clock, so each truth
sample takes the latest reference stamped at or before it (the latest-value semantics of
that mode). A bag without run information is analysed with the time model its stamps
show, and says so (``RecordedRun.notes``); its actuator limit must then be given.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shaped_control import __version__, wire
from shaped_control.bag.cdr import StampedJoints, decode_joint_state, decode_joint_trajectory_point
from shaped_control.bag.reader import BagReader, TruncatedBagWarning, open_bag
from shaped_control.core.errors import BagError, ShapedControlError, require_positive
from shaped_control.core.metrics import RunSignals
from shaped_control.core.parameters import TimeModel
from shaped_control.core.scenario import Scenario, missing_nodes

#: The topics the analysis needs and how to decode them.
_TOPICS: dict[str, Callable[[bytes], StampedJoints]] = {
    wire.REFERENCE_RAW: decode_joint_trajectory_point,
    wire.REFERENCE_SHAPED: decode_joint_trajectory_point,
    wire.TRUTH: decode_joint_state,  # both masses, and the effort the actuator applied
}


#: Optional topics that give the controller's command before any clamp: every effort it
#: sent, and the law's own output at the steps where it clamped.
_COMMAND_TOPICS = (wire.EFFORT, wire.SATURATION)


class MissingLimitError(BagError):
    """The bag does not say the actuator limit, and none was given."""


@dataclass(frozen=True)
class RecordedRun:
    """A bag's signals, joined on stamps, and what was learnt while reading it."""

    path: Path
    signals: RunSignals
    truncated: bool
    run_info: dict[str, object]
    dropped_samples: int  # lockstep: stamps present on some needed topics but not on all
    time_model: TimeModel
    scenario: Scenario | None  # rebuilt from the run information (None: the bag has none)
    notes: tuple[str, ...] = field(default=())  # what was inferred, for the user to read

    @property
    def lockstep(self) -> bool:
        """Whether the run was recorded in lockstep (stamps are sim time)."""
        return self.time_model is TimeModel.LOCKSTEP

    @property
    def planned_end_s(self) -> float | None:
        """When the recorded run's shaped trajectory ends (s), if the bag says."""
        return None if self.scenario is None else self.scenario.planned_end_s

    @property
    def ends_early(self) -> bool:
        """Whether the recording stops before the end of the shaped trajectory."""
        end = self.planned_end_s
        return end is not None and float(self.signals.t_s[-1]) < end - 1e-9


def run_info_record(params: Mapping[str, Mapping[str, object]], **extra: str) -> dict[str, str]:
    """The run-information record of every loop node's values, as ``run_info`` reads it.

    ``extra``: more string entries (who collected it, what is missing).
    """
    return {
        wire.RUN_INFO_PARAMS: json.dumps({node: dict(values) for node, values in params.items()}),
        "package_version": __version__,
        **extra,
    }


def run_info(reader: BagReader) -> dict[str, object]:
    """The run information stored in the bag ({} if there is none); JSON values decoded."""
    record = reader.metadata().get(wire.RUN_INFO, {})
    info: dict[str, object] = {}
    for key, text in record.items():
        try:
            info[key] = json.loads(text)
        except json.JSONDecodeError:
            info[key] = text
    return info


def scenario_from(info: dict[str, object], path: str | Path) -> tuple[Scenario | None, str]:
    """The Scenario of the run information, or None and why there is none.

    None if the bag holds no run information or lacks a node's values (a recorder that
    never heard from it). Raises BagError if the stored values are not a valid run (wrong
    types, values out of range): the analysis never fills anything in.
    """
    if not info:
        return None, "no run information"
    params = info.get(wire.RUN_INFO_PARAMS)
    if not isinstance(params, dict):
        raise BagError(
            f"bag {path}: its {wire.RUN_INFO} run information has no parameter values "
            f"({wire.RUN_INFO_PARAMS!r} is {params!r})"
        )
    missing = missing_nodes(params)
    if missing:
        return None, "the run information lacks the values of " + ", ".join(missing)
    try:
        return Scenario.from_node_values(params), ""
    except (ShapedControlError, TypeError, AttributeError) as error:
        raise BagError(f"bag {path}: its run information is not a valid run: {error}") from None


def _series(reader: BagReader, topic: str) -> dict[int, StampedJoints]:
    decode = _TOPICS.get(topic, decode_joint_state)
    by_stamp: dict[int, StampedJoints] = {}
    for raw in reader.messages([topic]):
        try:
            sample = decode(raw.data)
        except BagError as error:
            raise BagError(
                f"bag {reader.path}: {topic} at log time {raw.log_time_ns} ns: {error}"
            ) from None
        by_stamp[sample.stamp_ns] = sample  # a repeated stamp (a looped replay): the last wins
    return by_stamp


def _require_finite(path: str | Path, stamps: list[int], **series: np.ndarray) -> None:
    """Refuse a bag whose signals hold NaN or infinity: the graph never lets one through."""
    for name, values in series.items():
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise BagError(
                f"bag {path}: {name} is {values[bad[0]]} at stamp {stamps[bad[0]]} ns "
                f"(non-finite in {bad.size} of {values.size} samples): the graph never "
                "publishes one, so the bag is not a faithful recording"
            )


def _joint(sample: StampedJoints, name: str, field: str, topic: str) -> float:
    try:
        index = sample.names.index(name)
        return float(getattr(sample, field)[index])
    except (ValueError, IndexError):
        raise BagError(
            f"{topic} at stamp {sample.stamp_ns} ns has no {field} for joint {name}"
        ) from None


def _positions(series: dict[int, StampedJoints], stamps: list[int], topic: str) -> np.ndarray:
    return np.array([_joint(series[s], wire.M1, "position", topic) for s in stamps])


def _latest(series: dict[int, StampedJoints], at_ns: np.ndarray, topic: str) -> np.ndarray:
    """Position of m1 in the latest sample stamped at or before each time (NaN before any)."""
    stamps = np.array(sorted(series), dtype=np.int64)
    values = _positions(series, list(stamps), topic)
    index = np.searchsorted(stamps, at_ns, side="right") - 1
    return np.where(index >= 0, values[np.clip(index, 0, None)], np.nan)


def _commands(
    reader: BagReader, stamps: list[int], lockstep: bool
) -> tuple[np.ndarray | None, str]:
    """The command before any clamp at each stamp, or None and why it is not known."""
    if wire.EFFORT not in reader.topics():
        return None, f"no {wire.EFFORT} in the bag: the command before the clamp is unknown"
    commanded = _series(reader, wire.EFFORT)
    if wire.SATURATION in reader.topics():
        commanded.update(_series(reader, wire.SATURATION))  # the law's output where it clamped
    if not commanded:
        return None, f"{wire.EFFORT} is empty: the command before the clamp is unknown"
    known = sorted(commanded)
    if lockstep:  # the command that answers each state, at its stamp
        chosen = [s if s in commanded else None for s in stamps]
    else:  # the latest command sent at or before each truth sample
        index = np.searchsorted(known, stamps, side="right") - 1
        chosen = [known[i] if i >= 0 else None for i in index.tolist()]
    missing = chosen.count(None)
    if missing:
        return None, (
            f"{missing} samples have no {wire.EFFORT}: the command before the clamp is unknown"
        )
    return np.array([_joint(commanded[s], wire.M1, "effort", wire.EFFORT) for s in chosen]), ""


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


def _time_model_from_stamps(
    raw: dict[int, StampedJoints], shaped: dict[int, StampedJoints], truth: dict[int, StampedJoints]
) -> tuple[TimeModel, str]:
    """Lockstep if most truth stamps have both references at the same stamp; and why."""
    joined = len(set(truth) & set(raw) & set(shaped))
    model = TimeModel.LOCKSTEP if 2 * joined >= len(truth) else TimeModel.REALTIME
    return model, (
        f"the time model ({model.value}) is read from the stamps: {joined} of "
        f"{len(truth)} truth samples have both references at their stamp"
    )


def load_run(path: str | Path, umax_n: float | None = None) -> RecordedRun:
    """Read a bag and join its references to its truth samples (see the module docstring).

    ``umax_n`` overrides the bag's actuator limit. Raises MissingLimitError if neither
    the bag nor the caller gives one, BagError if the bag cannot be analysed.
    """
    reader, truncated = _open(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedBagWarning)
        series = {topic: _series(reader, topic) for topic in _TOPICS}
    raw, shaped, truth = (series[t] for t in _TOPICS)
    info = run_info(reader)
    scenario, lacking = scenario_from(info, path)
    notes: list[str] = []
    if scenario is not None:
        time_model = scenario.time_model
    else:
        time_model, note = _time_model_from_stamps(raw, shaped, truth)
        notes.append(f"{lacking}: {note}")
    if time_model is TimeModel.LOCKSTEP:
        stamps = sorted(set(raw) & set(shaped) & set(truth))
        last = max(truth, default=0)
        dropped = len({s for s in set(raw) | set(shaped) | set(truth) if s <= last}) - len(stamps)
        raw_pos = _positions(raw, stamps, wire.REFERENCE_RAW)
        shaped_pos = _positions(shaped, stamps, wire.REFERENCE_SHAPED)
    else:
        stamps, dropped = sorted(truth), 0
        at_ns = np.array(stamps, dtype=np.int64)
        raw_pos = _latest(raw, at_ns, wire.REFERENCE_RAW)
        shaped_pos = _latest(shaped, at_ns, wire.REFERENCE_SHAPED)
        known = ~(np.isnan(raw_pos) | np.isnan(shaped_pos))
        stamps = [s for s, ok in zip(stamps, known, strict=True) if ok]
        raw_pos, shaped_pos = raw_pos[known], shaped_pos[known]
    if len(stamps) < 2:
        raise BagError(
            f"bag {path} holds {len(stamps)} sample(s) with the reference, the shaped reference "
            f"and the truth together ({time_model.value} time model): nothing to analyse"
        )
    if umax_n is not None:
        limit = require_positive("umax_n", umax_n, f"bag {path}")
    elif scenario is not None:
        limit = scenario.umax_n
    else:
        raise MissingLimitError(f"bag {path} does not say the actuator limit ({lacking})")
    origin = stamps[0]
    x1 = np.array([_joint(truth[s], wire.M1, "position", wire.TRUTH) for s in stamps])
    x2 = np.array([_joint(truth[s], wire.M2, "position", wire.TRUTH) for s in stamps])
    effort = np.array([_joint(truth[s], wire.M1, "effort", wire.TRUTH) for s in stamps])
    _require_finite(
        path, stamps, **{
            f"{wire.REFERENCE_RAW} position of {wire.M1}": raw_pos,
            f"{wire.REFERENCE_SHAPED} position of {wire.M1}": shaped_pos,
            f"{wire.TRUTH} position of {wire.M1}": x1,
            f"{wire.TRUTH} position of {wire.M2}": x2,
            f"{wire.TRUTH} effort of {wire.M1}": effort,
        },
    )  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedBagWarning)
        command, unknown = _commands(reader, stamps, time_model is TimeModel.LOCKSTEP)
    if unknown:
        notes.append(unknown)
    signals = RunSignals(
        t_s=(np.array(stamps, dtype=np.int64) - origin) / wire.NS_PER_S,
        raw_pos=raw_pos,
        shaped_pos=shaped_pos,
        x1=x1,
        x2=x2,
        effort_n=effort,
        umax_n=limit,
        command_n=command,
    )
    return RecordedRun(
        path=Path(path),
        signals=signals,
        truncated=truncated,
        run_info=info,
        dropped_samples=dropped,
        time_model=time_model,
        scenario=scenario,
        notes=tuple(notes),
    )
