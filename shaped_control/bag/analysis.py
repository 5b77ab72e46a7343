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

The joined signals go to a ``SignalStore`` (a temporary file, read back a chunk at a
time), not into memory: a lockstep bag whose topics come in stamp order, as the graph
records them, is joined a segment of stamps at a time while it is read, so an hour at
1 kHz is analysed in the memory of a chunk (``core.chunked_metrics`` measures the store).
"""

from __future__ import annotations

import functools
import json
import math
import tempfile
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from shaped_control import __version__, wire
from shaped_control.bag.columns import Columns, Wanted, decode_block, joined, require_types
from shaped_control.bag.reader import BagReader, TruncatedBagWarning, open_bag
from shaped_control.core.errors import BagError, ShapedControlError, require_positive
from shaped_control.core.metrics import RunSignals
from shaped_control.core.parameters import TimeModel
from shaped_control.core.scenario import Scenario, missing_nodes

#: The topics the analysis needs and the values it takes from each.
_TOPICS: dict[str, tuple[Wanted, ...]] = {
    wire.REFERENCE_RAW: (Wanted("position", wire.M1),),
    wire.REFERENCE_SHAPED: (Wanted("position", wire.M1),),
    # both masses, and the effort the actuator applied
    wire.TRUTH: (
        Wanted("position", wire.M1),
        Wanted("position", wire.M2),
        Wanted("effort", wire.M1),
    ),
}


#: Optional topics that give the controller's command before any clamp: every effort it
#: sent, and the law's own output at the steps where it clamped.
_COMMAND_TOPICS = (wire.EFFORT, wire.SATURATION)
_WANTED = {**_TOPICS, **dict.fromkeys(_COMMAND_TOPICS, (Wanted("effort", wire.M1),))}


#: Truth samples gathered before the samples that every topic has passed are joined.
_SEGMENT_SAMPLES = 16_384
#: Steps by which the joined stamps trail the least advanced topic (late messages).
_SLACK_STEPS = 64
#: The store's columns: t_s, raw_pos, shaped_pos, x1, x2, effort_n, command_n.
_STORED = ("t_s", "raw_pos", "shaped_pos", "x1", "x2", "effort_n", "command_n")
#: Rows of the store in one chunk read back (7 float64 a row: 0.9 MB).
_CHUNK_ROWS = 16_384


class MissingLimitError(BagError):
    """The bag does not say the actuator limit, and none was given."""


class SignalStore:
    """A run's joined signals in a temporary file, read back a chunk at a time.

    Rows of seven float64 (``_STORED``), in sample order: 56 bytes a sample on disk, and in
    memory only the chunk being read. A ``core.chunked_metrics.ChunkedSignals``.
    """

    def __init__(self, umax_n: float, has_command: bool) -> None:
        self.umax_n = umax_n
        self.has_command = has_command
        self._file = tempfile.TemporaryFile()  # noqa: SIM115 (lives as long as the store)
        self._rows = 0
        self.first_s = self.last_s = math.nan

    @classmethod
    def of(cls, signals: RunSignals) -> SignalStore:
        """A store holding ``signals``."""
        store = cls(signals.umax_n, signals.command_n is not None)
        store.append(signals)
        return store

    def __len__(self) -> int:
        """The samples held."""
        return self._rows

    def append(self, signals: RunSignals) -> None:
        """Add samples after those held (a missing command is stored as NaN)."""
        n = len(signals.t_s)
        if not n:
            return
        rows = np.empty((n, len(_STORED)))
        for j, name in enumerate(_STORED[:-1]):
            rows[:, j] = getattr(signals, name)
        rows[:, -1] = np.nan if signals.command_n is None else signals.command_n
        self._file.seek(self._rows * rows.itemsize * len(_STORED))
        rows.tofile(self._file)
        if not self._rows:
            self.first_s = float(rows[0, 0])
        self._rows += n
        self.last_s = float(rows[-1, 0])

    def chunks(self, rows: int = _CHUNK_ROWS) -> Iterator[RunSignals]:
        """The samples, ``rows`` at a time, in order."""
        for start in range(0, self._rows, rows):
            self._file.seek(start * 8 * len(_STORED))
            count = min(rows, self._rows - start) * len(_STORED)
            yield self._signals(np.fromfile(self._file, count=count).reshape(-1, len(_STORED)))

    def load(self) -> RunSignals:
        """Every sample, as one RunSignals of contiguous arrays."""
        self._file.seek(0)
        rows = np.fromfile(self._file, count=self._rows * len(_STORED))
        return self._signals(rows.reshape(-1, len(_STORED)).T.copy().T)

    def _signals(self, rows: np.ndarray) -> RunSignals:
        columns = dict(zip(_STORED, rows.T, strict=True))
        if not self.has_command:
            columns["command_n"] = None
        return RunSignals(**columns, umax_n=self.umax_n)


@dataclass(frozen=True)
class RecordedRun:
    """A bag's signals, joined on stamps, and what was learnt while reading it.

    ``store`` holds the signals out of memory; ``signals`` reads them all into it.
    """

    path: Path
    store: SignalStore
    truncated: bool
    run_info: dict[str, object]
    dropped_samples: int  # lockstep: stamps present on some needed topics but not on all
    time_model: TimeModel
    scenario: Scenario | None  # rebuilt from the run information (None: the bag has none)
    notes: tuple[str, ...] = field(default=())  # what was inferred, for the user to read

    @functools.cached_property
    def signals(self) -> RunSignals:
        """Every signal of the run in memory (0.05 KB a sample: a long bag streams ``store``)."""
        return self.store.load()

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
        return end is not None and self.store.last_s < end - 1e-9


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


class _Series(NamedTuple):
    """One topic's samples by stamp: sorted unique stamps, a repeated one's last values."""

    stamp_ns: np.ndarray  # (n,) int64, increasing
    values: np.ndarray  # (n, wanted)
    missing: np.ndarray  # (n, wanted) bool

    def at(self, stamps: np.ndarray, topic: str) -> np.ndarray:
        """The values at ``stamps`` (each one of ours); BagError if one lacks a value."""
        index = np.searchsorted(self.stamp_ns, stamps)
        lacking = self.missing[index].any(axis=1)
        if lacking.any():
            k = int(np.flatnonzero(lacking)[0])
            field, joint = _WANTED[topic][int(np.flatnonzero(self.missing[index[k]])[0])]
            raise BagError(f"{topic} at stamp {int(stamps[k])} ns has no {field} for joint {joint}")
        return self.values[index]


def _read_series(reader: BagReader) -> tuple[dict[str, _Series], list[str]]:
    """Every needed topic (and the command topics the bag has), in one pass, block by block.

    The memory is one chunk's and the columns' (a few numbers per step), whatever the
    bag's length. The command before any clamp is ``/plant/effort``'s, overridden by the
    law's own output (``/controller/saturation``) at the steps where it clamped. Also
    returns a note per needed topic that has two different values for one stamp.
    """
    present = [topic for topic in _COMMAND_TOPICS if topic in reader.topics()]
    parts: dict[str, list[Columns]] = {topic: [] for topic in (*_TOPICS, *present)}
    for block in reader.blocks(parts):
        try:
            parts[block.topic].append(decode_block(block, _WANTED[block.topic]))
        except BagError as error:
            raise BagError(f"bag {reader.path}: {error}") from None
    series: dict[str, _Series] = {}
    notes: list[str] = []
    for topic in _TOPICS:
        columns = joined(parts[topic], len(_WANTED[topic]))
        series[topic] = _by_stamp(columns, keep_last=False)
        if len(series[topic].stamp_ns) < len(columns.stamp_ns):  # a stamp came twice
            notes += _conflicts(topic, columns)
    if wire.EFFORT in parts:  # the saturation's samples after the effort's: they win
        commands = parts[wire.EFFORT] + parts.get(wire.SATURATION, [])
        series[wire.EFFORT] = _by_stamp(joined(commands, 1), keep_last=True)
    return series, notes


def _by_stamp(columns: Columns, *, keep_last: bool) -> _Series:
    """The samples by stamp; of a repeated stamp, the first or the last one read."""
    stamps = columns.stamp_ns[::-1] if keep_last else columns.stamp_ns
    unique, first = np.unique(stamps, return_index=True)
    keep = len(stamps) - 1 - first if keep_last else first
    return _Series(unique, columns.values[keep], columns.missing[keep])


def _conflicts(topic: str, columns: Columns) -> list[str]:
    """A note if a stamp of ``topic`` carries two different values (else none).

    A looped replay repeats a stamp with the same values: no conflict. A node that
    published a stamp again with other values (a restarted shaper rebuilding its history)
    does: the first value recorded, the one the loop received first, is the one kept.
    """
    order = np.argsort(columns.stamp_ns, kind="stable")
    stamps, values = (
        columns.stamp_ns[order],
        np.where(columns.missing, np.nan, columns.values)[order],
    )
    repeat = np.flatnonzero(stamps[1:] == stamps[:-1]) + 1
    if not repeat.size:
        return []
    first = np.searchsorted(stamps, stamps[repeat])  # the first sample of each repeated stamp
    differ = ~np.all(
        (values[repeat] == values[first]) | (np.isnan(values[repeat]) & np.isnan(values[first])),
        axis=1,
    )
    if not differ.any():
        return []
    bad = np.unique(stamps[repeat][differ])
    gap = float(np.nanmax(np.abs(values[repeat][differ] - values[first][differ]), initial=0.0))
    return [
        f"{topic}: {len(bad)} stamps carry two different values (t = {bad[0] / wire.NS_PER_S:.3f} "
        f"to {bad[-1] / wire.NS_PER_S:.3f} s, up to {gap:.3g} apart; a node published them again, "
        "as after a restart): the first value recorded, which the loop received first, is kept"
    ]


def _require_finite(path: str | Path, stamps: np.ndarray, **series: np.ndarray) -> None:
    """Refuse a bag whose signals hold NaN or infinity: the graph never lets one through."""
    for name, values in series.items():
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise BagError(
                f"bag {path}: {name} is {values[bad[0]]} at stamp {stamps[bad[0]]} ns "
                f"(non-finite in {bad.size} of {values.size} samples): the graph never "
                "publishes one, so the bag is not a faithful recording"
            )


def _latest(series: _Series, at_ns: np.ndarray, topic: str) -> np.ndarray:
    """Position of m1 in the latest sample stamped at or before each time (NaN before any)."""
    index = np.searchsorted(series.stamp_ns, at_ns, side="right") - 1
    known = index >= 0
    values = np.full(len(at_ns), np.nan)
    values[known] = series.at(series.stamp_ns[index[known]], topic)[:, 0]
    return values


def _commands(
    series: dict[str, _Series], stamps: np.ndarray, lockstep: bool
) -> tuple[np.ndarray | None, str]:
    """The command before any clamp at each stamp, or None and why it is not known."""
    commanded = series.get(wire.EFFORT)
    if commanded is None:
        return None, f"no {wire.EFFORT} in the bag: the command before the clamp is unknown"
    if not len(commanded.stamp_ns):
        return None, f"{wire.EFFORT} is empty: the command before the clamp is unknown"
    known = commanded.stamp_ns
    if lockstep:  # the command that answers each state, at its stamp
        index = np.minimum(np.searchsorted(known, stamps), len(known) - 1)
        present = known[index] == stamps
    else:  # the latest command sent at or before each truth sample
        index = np.searchsorted(known, stamps, side="right") - 1
        present = index >= 0
    missing = int((~present).sum())
    if missing:
        return None, (
            f"{missing} samples have no {wire.EFFORT}: the command before the clamp is unknown"
        )
    return commanded.at(known[index], wire.EFFORT)[:, 0], ""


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
    require_types(path, reader.topics(), {topic: wire.TOPIC_TYPES[topic] for topic in _WANTED})
    return reader, truncated


def _time_model_from_stamps(raw: _Series, shaped: _Series, truth: _Series) -> tuple[TimeModel, str]:
    """Lockstep if most truth stamps have both references at the same stamp; and why."""
    joined_stamps = np.intersect1d(
        np.intersect1d(truth.stamp_ns, raw.stamp_ns, assume_unique=True),
        shaped.stamp_ns,
        assume_unique=True,
    )
    joined_count, total = len(joined_stamps), len(truth.stamp_ns)
    model = TimeModel.LOCKSTEP if 2 * joined_count >= total else TimeModel.REALTIME
    return model, (
        f"the time model ({model.value}) is read from the stamps: {joined_count} of "
        f"{total} truth samples have both references at their stamp"
    )


class _Joined(NamedTuple):
    """The samples where the references and the truth are known together."""

    stamps: np.ndarray  # (n,) int64 ns
    raw_pos: np.ndarray
    shaped_pos: np.ndarray
    dropped: int  # lockstep: stamps present on some needed topics but not on all


def _join(series: dict[str, _Series], time_model: TimeModel) -> _Joined:
    """The samples to analyse, from the three topics' series.

    Lockstep: the stamps all three share. Realtime: each truth sample with the latest
    references stamped at or before it.
    """
    raw, shaped, truth = (series[t] for t in _TOPICS)
    if time_model is TimeModel.LOCKSTEP:
        stamps = np.intersect1d(
            np.intersect1d(raw.stamp_ns, shaped.stamp_ns, assume_unique=True),
            truth.stamp_ns,
            assume_unique=True,
        )
        last = int(truth.stamp_ns[-1]) if len(truth.stamp_ns) else 0
        seen = np.union1d(np.union1d(raw.stamp_ns, shaped.stamp_ns), truth.stamp_ns)
        return _Joined(
            stamps,
            raw.at(stamps, wire.REFERENCE_RAW)[:, 0],
            shaped.at(stamps, wire.REFERENCE_SHAPED)[:, 0],
            int((seen <= last).sum()) - len(stamps),
        )
    stamps = truth.stamp_ns
    raw_pos = _latest(raw, stamps, wire.REFERENCE_RAW)
    shaped_pos = _latest(shaped, stamps, wire.REFERENCE_SHAPED)
    known = ~(np.isnan(raw_pos) | np.isnan(shaped_pos))
    return _Joined(stamps[known], raw_pos[known], shaped_pos[known], 0)


def _limit(
    path: str | Path, umax_n: float | None, scenario: Scenario | None, lacking: str
) -> float:
    """The actuator limit: the caller's, else the run information's; MissingLimitError."""
    if umax_n is not None:
        return require_positive("umax_n", umax_n, f"bag {path}")
    if scenario is not None:
        return scenario.umax_n
    raise MissingLimitError(f"bag {path} does not say the actuator limit ({lacking})")


def _late_start(first: int, time_model: TimeModel, scenario: Scenario | None) -> list[str]:
    """Lockstep: a note if the bag's first sample (stamp ``first``) is not the run's first step."""
    if time_model is not TimeModel.LOCKSTEP or first <= 0:
        return []
    step = f" (step {first // scenario.period_ns})" if scenario is not None else ""
    return [
        "the bag does not begin at the run's first step: its first sample is "
        f"t={first / wire.NS_PER_S:.3f} s{step}, so the times and metrics cover the "
        "recorded part only (start the recorder first, and run the graph with "
        "--wait-for-recorder)"
    ]


def _recording_failure(reader: BagReader) -> list[str]:
    """A note if the recorder could not write the whole run (a full disk): why, and how much."""
    record = reader.metadata().get(wire.RECORDER_INFO, {})
    failure = record.get("write_failure", "")
    if not failure:
        return []
    return [
        f"the recording stopped early ({failure}): {record.get('not_written', '?')} messages "
        "the recorder received are not in the bag, so the metrics cover the written part only"
    ]


def _signals(  # noqa: PLR0917
    path: str | Path, joined: _Joined, series: dict[str, _Series], limit: float, lockstep: bool,
    origin_ns: int,
) -> tuple[RunSignals, str]:  # fmt: skip
    """The metrics' signals from the joined samples, checked finite; and why no command.

    Times are from the stamp ``origin_ns`` (the run's first joined sample).
    """
    stamps = joined.stamps
    x1, x2, effort = series[wire.TRUTH].at(stamps, wire.TRUTH).T
    _require_finite(
        path, stamps, **{
            f"{wire.REFERENCE_RAW} position of {wire.M1}": joined.raw_pos,
            f"{wire.REFERENCE_SHAPED} position of {wire.M1}": joined.shaped_pos,
            f"{wire.TRUTH} position of {wire.M1}": x1,
            f"{wire.TRUTH} position of {wire.M2}": x2,
            f"{wire.TRUTH} effort of {wire.M1}": effort,
        },
    )  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedBagWarning)
        command, unknown = _commands(series, stamps, lockstep)
    signals = RunSignals(
        t_s=(stamps - origin_ns) / wire.NS_PER_S,
        raw_pos=joined.raw_pos,
        shaped_pos=joined.shaped_pos,
        x1=x1,
        x2=x2,
        effort_n=effort,
        umax_n=limit,
        command_n=command,
    )
    return signals, unknown


def load_run(path: str | Path, umax_n: float | None = None) -> RecordedRun:
    """Read a bag and join its references to its truth samples (see the module docstring).

    ``umax_n`` overrides the bag's actuator limit. Raises MissingLimitError if neither
    the bag nor the caller gives one, BagError if the bag cannot be analysed. What was
    inferred or kept is said in ``notes``: a time model read from the stamps, a bag that
    begins after the run's first step, a stamp that carries two values.

    A lockstep bag whose topics come in stamp order (as the graph records them) is joined
    segment by segment as it is read (``_streamed``): its memory is a chunk's, whatever its
    length. Any other bag, or one with something to say (a repeated stamp with another
    value, a sample lacking a topic or a value), is read again and joined whole
    (``_whole``): the same signals and notes, in memory.
    """
    reader, truncated = _open(path)
    try:
        return _streamed(reader, path, umax_n, truncated)
    except _NotStreamedError:
        return _whole(reader, path, umax_n, truncated)


class _NotStreamedError(Exception):
    """The bag cannot be joined segment by segment: it is joined whole instead."""


class _Segments:
    """The samples of a lockstep bag, joined a segment of stamps at a time into a store.

    Every sample of a stamp below ``done`` is joined: a sample read later with such a stamp
    means the topics do not come in stamp order (``_NotStreamedError``). ``done`` trails
    the least advanced topic by ``slack_ns``: a message recorded a little after the next
    step's (a clamp's, delivered late) is still in time.
    """

    def __init__(
        self, path: str | Path, topics: tuple[str, ...], store: SignalStore, slack_ns: int
    ) -> None:
        self.path, self.store, self.slack_ns = path, store, slack_ns
        self.pending: dict[str, list[Columns]] = {topic: [] for topic in topics}
        dense = [t for t in topics if t != wire.SATURATION]  # a clamp's topic is sparse
        self.latest: dict[str, int | None] = dict.fromkeys(dense)
        self.done = -math.inf
        self.waiting = 0  # truth samples not yet joined
        self.origin: int | None = None  # the first joined stamp
        self.unknown = ""

    def add(self, topic: str, columns: Columns) -> None:
        """One block's columns; joins what every topic has passed once enough is waiting."""
        stamps = columns.stamp_ns
        if not stamps.size:
            return
        if int(stamps.min()) < self.done:
            raise _NotStreamedError
        self.pending[topic].append(columns)
        if topic in self.latest:
            self.latest[topic] = max(self.latest[topic] or int(stamps[0]), int(stamps.max()))
        self.waiting += stamps.size if topic == wire.TRUTH else 0
        if self.waiting >= _SEGMENT_SAMPLES and None not in self.latest.values():
            self.join(min(v for v in self.latest.values() if v is not None) - self.slack_ns)

    def join(self, cut: float) -> None:
        """Join every pending sample stamped below ``cut`` into the store."""
        segment: dict[str, Columns] = {}
        for topic, parts in self.pending.items():
            columns = joined(parts, len(_WANTED[topic]))
            below = columns.stamp_ns < cut
            segment[topic] = Columns(*(c[below] for c in columns))
            self.pending[topic] = (
                [Columns(*(c[~below] for c in columns))] if not below.all() else []
            )
        self.done = cut
        self.waiting = sum(len(c.stamp_ns) for c in self.pending[wire.TRUTH])
        self._store(segment)

    def _store(self, segment: dict[str, Columns]) -> None:
        """Join one segment's samples, as ``_whole`` would, and store them; else refuse."""
        series: dict[str, _Series] = {}
        for topic in _TOPICS:
            series[topic] = _by_stamp(segment[topic], keep_last=False)
            if len(series[topic].stamp_ns) < len(segment[topic].stamp_ns) and _conflicts(
                topic, segment[topic]
            ):
                raise _NotStreamedError
        if wire.EFFORT in segment:
            commands = [
                segment[wire.EFFORT],
                *([segment[wire.SATURATION]] if wire.SATURATION in segment else []),
            ]
            series[wire.EFFORT] = _by_stamp(joined(commands, 1), keep_last=True)
        together = _join(series, TimeModel.LOCKSTEP)
        if any(len(series[t].stamp_ns) != len(together.stamps) for t in _TOPICS):
            raise _NotStreamedError  # a stamp lacks a topic: the whole bag counts them
        if not len(together.stamps):
            return
        if self.origin is None:
            self.origin = int(together.stamps[0])
        limit = self.store.umax_n
        signals, unknown = _signals(self.path, together, series, limit, True, self.origin)
        if unknown and wire.EFFORT in segment:
            raise _NotStreamedError
        self.unknown = unknown
        self.store.append(signals)


def _streamed(
    reader: BagReader, path: str | Path, umax_n: float | None, truncated: bool
) -> RecordedRun:
    """``load_run`` of a lockstep bag in stamp order, segment by segment; else _NotStreamedError."""
    info = run_info(reader)
    try:
        scenario, lacking = scenario_from(info, path)
        if scenario is None or scenario.time_model is not TimeModel.LOCKSTEP:
            raise _NotStreamedError
        limit = _limit(path, umax_n, scenario, lacking)
    except BagError:
        raise _NotStreamedError from None
    topics = (*_TOPICS, *(t for t in _COMMAND_TOPICS if t in reader.topics()))
    store = SignalStore(limit, wire.EFFORT in topics)
    segments = _Segments(path, topics, store, _SLACK_STEPS * scenario.period_ns)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedBagWarning)
        try:
            for block in reader.blocks(topics):
                segments.add(block.topic, decode_block(block, _WANTED[block.topic]))
            segments.join(math.inf)
        except BagError:
            raise _NotStreamedError from None
    if len(segments.store) < 2 or segments.origin is None:
        raise _NotStreamedError
    notes = _late_start(segments.origin, scenario.time_model, scenario)
    notes += _recording_failure(reader)
    return RecordedRun(
        path=Path(path),
        store=segments.store,
        truncated=truncated,
        run_info=info,
        dropped_samples=0,
        time_model=scenario.time_model,
        scenario=scenario,
        notes=(*notes, *([segments.unknown] if segments.unknown else [])),
    )


def _whole(
    reader: BagReader, path: str | Path, umax_n: float | None, truncated: bool
) -> RecordedRun:
    """``load_run`` with every topic read into memory and joined at once."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedBagWarning)
        series, notes = _read_series(reader)
    info = run_info(reader)
    scenario, lacking = scenario_from(info, path)
    if scenario is not None:
        time_model = scenario.time_model
    else:
        time_model, note = _time_model_from_stamps(*(series[t] for t in _TOPICS))
        notes.append(f"{lacking}: {note}")
    joined = _join(series, time_model)
    if len(joined.stamps) < 2:
        raise BagError(
            f"bag {path} holds {len(joined.stamps)} sample(s) with the reference, the shaped "
            f"reference and the truth together ({time_model.value} time model): nothing to analyse"
        )
    limit = _limit(path, umax_n, scenario, lacking)
    first = int(joined.stamps[0])
    notes += _late_start(first, time_model, scenario) + _recording_failure(reader)
    lockstep = time_model is TimeModel.LOCKSTEP
    signals, unknown = _signals(path, joined, series, limit, lockstep, first)
    return RecordedRun(
        path=Path(path),
        store=SignalStore.of(signals),
        truncated=truncated,
        run_info=info,
        dropped_samples=joined.dropped,
        time_model=time_model,
        scenario=scenario,
        notes=(*notes, *([unknown] if unknown else [])),
    )
