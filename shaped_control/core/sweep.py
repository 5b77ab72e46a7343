"""Sweeps: which runs a grid or a random sample holds, and what one row of a sweep reports.

A sweep is given as axes, one per parameter, in the CLI's ``-p node.name=SPEC`` syntax:

- ``start:stop:count``: ``count`` (>= 2) evenly spaced values from start to stop, both ends
  included (numpy's linspace; integers for an integer parameter);
- ``a,b,c``: exactly these values (commas inside ``[...]`` belong to a list value);
- ``value``: one value, the same in every row.

A grid is the Cartesian product of its axes, whatever their kinds (a range of 4 and a list
of 2 give 8 rows; the last axis varies fastest). A random sample (``random_rows``) draws
every row independently: a range uniformly within start:stop (its count must be left out),
a list uniformly among its values, a single value as it is. A row is a tuple of ``-p``
texts (``plant.m1_kg=2.0``): the simulator's own ``config.cli_override`` and
``config.resolve_run`` then validate it exactly as ``shaped-control simulate -p`` does.

A row's record (``row_record``) holds that run's metrics in its own residual window (what
``simulate`` prints for the same parameters), the residual of its unshaped twin (same
parameters, ``shaper.type=none``) measured in that same window, the reduction
``1 - residual / unshaped residual``, and the hidden mode of the plant with the shaper's
theoretical residual vibration V there.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from shaped_control.core.errors import ConfigError, clip
from shaped_control.core.metrics import Metrics, reduction
from shaped_control.core.parameters import OTHER_SECTIONS, PARAMETERS, ParamSpec
from shaped_control.core.scenario import Scenario
from shaped_control.core.shapers import residual_vibration
from shaped_control.core.simulation import shared_residual_window, simulate_metrics

#: Most rows in one sweep (each costs a simulation of about 10,000 steps and its twin).
MAX_ROWS = 100_000
#: The override that makes a row's unshaped twin.
TWIN = "shaper.type=none"
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_COUNT = re.compile(r"[0-9]+")
#: A row: ``-p`` texts, one per axis.
Row = tuple[str, ...]


@dataclass(frozen=True)
class Axis:
    """One swept parameter: its ``-p`` key and its values (as ``-p`` value texts)."""

    key: str  # node.name, or a shared name alone (control_period_s)
    values: tuple[str, ...]  # a list, a single value, or a range's grid values
    low: float | None = None  # a range's start and stop (None for a list)
    high: float | None = None
    integer: bool = False  # an integer parameter: a range draws integers

    @property
    def is_range(self) -> bool:
        """Whether the axis was given as start:stop[:count]."""
        return self.low is not None


def parameter_spec(key: str) -> ParamSpec | None:
    """The table's row of ``node.name`` (or a shared name alone); None if there is none."""
    node, _, name = key.rpartition(".")
    for spec in PARAMETERS:
        if spec.name == name and (spec.node == node or (spec.shared and node in ("", "/**"))):
            return spec
    return None


def _split_list(text: str) -> list[str]:
    """``a,b,[1, 2]`` -> ``['a', 'b', '[1, 2]']``: commas outside brackets separate values."""
    items, depth, current = [], 0, ""
    for char in text:
        depth += (char == "[") - (char == "]")
        if char == "," and depth == 0:
            items.append(current)
            current = ""
        else:
            current += char
    return [*items, current]


def _number_text(value: float, integer: bool) -> str:
    """A generated value as a ``-p`` text that reads back exactly (repr round-trips)."""
    if integer and float(value).is_integer():
        return str(int(value))
    return repr(float(value))


def parse_axis(text: str, *, random: bool = False) -> Axis:
    """One ``-p node.name=SPEC`` of a sweep (see the module's doc); ConfigError if bad.

    With ``random`` a range is ``start:stop`` (the sample's size is ``--random N``).
    """
    key, sep, spec = text.partition("=")
    where = f"-p {clip(text)}"
    if not sep or not key or not spec:
        raise ConfigError(
            f"{where} is not of the form node.name=SPEC (SPEC: start:stop:count, a,b,c or "
            "one value; e.g. -p plant.m1_kg=2:8:7)"
        )
    if key.rpartition(".")[0] in OTHER_SECTIONS:
        raise ConfigError(
            f"{where}: {clip(key)} does not change a simulation: sweep the loop's parameters "
            "(shaped-control params)"
        )
    parameter = parameter_spec(key)
    integer = parameter is not None and parameter.kind is int
    if ":" not in spec or spec.lstrip().startswith("["):
        values = tuple(_split_list(spec))
        if any(not value.strip() for value in values):
            raise ConfigError(f"{where}: an empty value in the list: expected a,b,c")
        return Axis(key, values)
    parts = spec.split(":")
    expected = "start:stop" if random else "start:stop:count"
    if len(parts) != (2 if random else 3):
        hint = " (--random draws the values: leave the count out)" if random else ""
        raise ConfigError(f"{where}: a range is {expected}{hint}, e.g. 2:8{'' if random else ':7'}")
    for part in parts[:2]:
        if not _NUMBER.fullmatch(part.strip()):
            raise ConfigError(f"{where}: {part!r} is not a number: a range is {expected}")
    low, high = float(parts[0]), float(parts[1])
    if not (math.isfinite(low) and math.isfinite(high)) or low > high:
        raise ConfigError(f"{where}: a range needs finite start <= stop, got {low:g} > {high:g}")
    if parameter is not None and parameter.kind not in (int, float):
        raise ConfigError(
            f"{where}: {key} takes {parameter.kind.__name__} values, not a range of numbers: "
            "list them (a,b,c)"
        )
    if random:
        return Axis(key, (), low, high, integer)
    count_text = parts[2].strip()
    if not _COUNT.fullmatch(count_text) or int(count_text) < 2:
        raise ConfigError(
            f"{where}: the count {parts[2]!r} must be a whole number >= 2 "
            "(one value needs no range: write -p name=value)"
        )
    count = int(count_text)
    if count > MAX_ROWS:
        raise ConfigError(f"{where}: the count {count} is more than a sweep's {MAX_ROWS} rows")
    grid = np.linspace(low, high, count)
    return Axis(key, tuple(_number_text(v, integer) for v in grid), low, high, integer)


def _check_axes(axes: Sequence[Axis]) -> None:
    keys = [axis.key for axis in axes]
    repeated = next((key for key in keys if keys.count(key) > 1), None)
    if repeated is not None:
        raise ConfigError(f"-p {clip(repeated)} is given twice: one axis per parameter")


def grid_rows(axes: Sequence[Axis]) -> list[Row]:
    """Every combination of the axes' values (the last axis fastest); at most MAX_ROWS."""
    _check_axes(axes)
    size = math.prod(len(axis.values) for axis in axes)
    if size > MAX_ROWS:
        raise ConfigError(f"the grid has {size} rows: at most {MAX_ROWS}; use fewer points")
    keys = [axis.key for axis in axes]
    return [
        tuple(f"{key}={value}" for key, value in zip(keys, combo, strict=True))
        for combo in itertools.product(*(axis.values for axis in axes))
    ]


def random_rows(axes: Sequence[Axis], count: int, seed: int) -> list[Row]:
    """``count`` rows drawn independently (numpy's PCG64 seeded with ``seed``): reproducible.

    A range is drawn uniformly in [start, stop) (an integer parameter: in [start, stop]
    whole numbers), a list uniformly among its values, a single value is kept.
    """
    _check_axes(axes)
    if not 1 <= count <= MAX_ROWS:
        raise ConfigError(f"--random {count}: expected 1 to {MAX_ROWS} rows")
    rng = np.random.default_rng(seed)
    columns = []
    for axis in axes:
        if not axis.is_range:
            picks = rng.integers(0, len(axis.values), count)
            columns.append([axis.values[i] for i in picks])
            continue
        assert axis.low is not None and axis.high is not None
        if axis.integer:
            low, high = math.ceil(axis.low), math.floor(axis.high)
            if low > high:
                raise ConfigError(f"-p {axis.key}={axis.low:g}:{axis.high:g} holds no integer")
            drawn = rng.integers(low, high, count, endpoint=True)
        else:
            drawn = rng.uniform(axis.low, axis.high, count)
        columns.append([_number_text(v, axis.integer) for v in drawn])
    return [
        tuple(f"{axis.key}={column[i]}" for axis, column in zip(axes, columns, strict=True))
        for i in range(count)
    ]


def twin_row(row: Row) -> Row:
    """The row's unshaped twin: the same overrides, then ``shaper.type=none`` on top."""
    return (*(text for text in row if not text.startswith("shaper.type=")), TWIN)


def batch_key(scenario: Scenario) -> tuple[int, int, str]:
    """What ``simulate_batch`` needs equal in one batch: period, sub-steps, controller kind."""
    return (scenario.period_ns, scenario.substeps, type(scenario.controller).__name__)


def flat_metrics(metrics: Metrics) -> dict[str, Any]:
    """``metrics.to_dict()`` flattened for a CSV: ``m1.rms_error``, ``residual.window_s.0``."""
    out: dict[str, Any] = {}

    def put(prefix: str, value: Any) -> None:
        if isinstance(value, Mapping):
            for key, item in value.items():
                put(f"{prefix}.{key}" if prefix else str(key), item)
        elif isinstance(value, list | tuple):
            for index, item in enumerate(value):
                put(f"{prefix}.{index}", item)
        else:
            out[prefix] = value

    put("", metrics.to_dict())
    return out


def pair_metrics(
    scenarios: Sequence[Scenario], pairs: Sequence[tuple[int, int]], settle_s: float
) -> list[tuple[Metrics, float]]:
    """Per (row, twin) pair of indices: the row's metrics, its twin's residual vibration.

    The row is measured in its own residual window, the twin in the window the two share,
    as ``compute_metrics`` and ``compare_metrics`` of their runs alone, reduced as one batch
    runs (``simulate_metrics``): no trace is kept. A run needed twice (a twin in one window
    for several rows) runs once; the windows are found once per pair of references.
    """
    windows: dict[tuple[Any, ...], tuple[float, float]] = {}
    runs: dict[tuple[int, tuple[float, float] | None], int] = {}  # (scenario, window) -> run
    chosen = []
    for row, twin in pairs:
        pair = [scenarios[row], scenarios[twin]]
        decides = tuple((s.trajectory, s.shaper, s.n_steps, s.period_ns) for s in pair)
        if decides not in windows:
            windows[decides] = shared_residual_window(pair, settle_s=settle_s)
        own, paired = (row, None), (twin, windows[decides])
        chosen.append((runs.setdefault(own, len(runs)), runs.setdefault(paired, len(runs))))
    measured = simulate_metrics(
        [scenarios[index] for index, _ in runs], settle_s=settle_s,
        residual_s=[window for _, window in runs],
    )  # fmt: skip
    return [(measured[own], measured[paired].residual.residual_vibration) for own, paired in chosen]


def row_record(scenario: Scenario, own: Metrics, unshaped: float) -> dict[str, Any]:
    """One row's record (see the module's doc), flat, from its metrics and its twin's residual.

    ``own``: the row's metrics in its own window; ``unshaped``: its twin's residual
    vibration in the window the two share (``pair_metrics`` gives both).
    """
    mode = scenario.plant.second_mode
    shaper = scenario.shaper
    theory = residual_vibration(shaper.amplitudes, shaper.times_s, mode.wn_rad_s, mode.zeta)
    return {
        **flat_metrics(own),
        "unshaped_residual_vibration": unshaped,
        "reduction": reduction(unshaped, own.residual.residual_vibration),
        "hidden_wn_rad_s": mode.wn_rad_s,
        "hidden_zeta": mode.zeta,
        "frequency_ratio": mode.wn_rad_s / shaper.modes[0].wn_rad_s if shaper.modes else None,
        "shaper_v": float(theory),
    }


#: Columns of a record that describe the run rather than measure how well it went.
DESCRIPTIVE = ("window", "duration", "hidden_", "frequency_ratio", "shaper_v", "unshaped_")
#: Metrics where a larger value is better (their worst case is the smallest).
LARGER_IS_BETTER = ("reduction",)


def metric_columns(records: Sequence[Mapping[str, Any]], parameters: Sequence[str]) -> list[str]:
    """The measured columns of ``records``, in their order (no parameter, no description)."""
    columns = list(records[0]) if records else []
    return [c for c in columns if c not in parameters and not any(d in c for d in DESCRIPTIVE)]


def worst_cases(
    records: Sequence[Mapping[str, Any]], columns: Sequence[str]
) -> dict[str, tuple[float, int]]:
    """For each column, its worst value over ``records`` and the index of that record.

    Worst is the largest (errors, residuals, effort), or the smallest for LARGER_IS_BETTER;
    records without a value (None) are skipped, and a column none has is left out.
    """
    worst: dict[str, tuple[float, int]] = {}
    for column in columns:
        sign = -1.0 if column in LARGER_IS_BETTER else 1.0
        found = [
            (sign * float(r[column]), i) for i, r in enumerate(records) if _number(r.get(column))
        ]
        if found:
            value, index = max(found, key=lambda pair: pair[0])  # the first of equals
            worst[column] = (sign * value, index)
    return worst


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
