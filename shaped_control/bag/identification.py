"""Read what identification needs from a bag: the effort, the measured x1, the accelerometer.

These are the signals a real machine records (no truth topic is read). The bag's run
information gives the actuator limit and the model of mass 1.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from shaped_control import wire
from shaped_control.bag.analysis import run_info, scenario_from
from shaped_control.bag.cdr import decode_imu, decode_joint_state, decode_joint_trajectory_point
from shaped_control.bag.reader import BagReader, TruncatedBagWarning, open_bag
from shaped_control.core.errors import BagError
from shaped_control.core.identify import IdentificationSignals, MassModel
from shaped_control.core.scenario import Scenario


def _series(reader: BagReader, topic: str, decode: Callable[[bytes], Any]) -> dict[int, Any]:
    """Every message of ``topic`` decoded, by stamp (a repeated stamp: the last wins)."""
    by_stamp: dict[int, Any] = {}
    for raw in reader.messages([topic]):
        try:
            sample = decode(raw.data)
        except BagError as error:
            raise BagError(
                f"bag {reader.path}: {topic} at log time {raw.log_time_ns} ns: {error}"
            ) from None
        by_stamp[sample.stamp_ns] = sample
    return by_stamp


def _value(sample: Any, field: str, topic: str) -> float:
    """The value of joint m1 in ``field`` of a decoded JointState or trajectory point."""
    try:
        return float(getattr(sample, field)[sample.names.index(wire.M1)])
    except (ValueError, IndexError):
        raise BagError(
            f"{topic} at stamp {sample.stamp_ns} ns has no {field} for joint m1"
        ) from None


def _latest(stamps: np.ndarray, values: np.ndarray, at_ns: np.ndarray) -> np.ndarray:
    """The value of the latest sample stamped at or before each time (NaN before any)."""
    index = np.searchsorted(stamps, at_ns, side="right") - 1
    return np.where(index >= 0, values[np.clip(index, 0, None)], np.nan)


def _require_finite(path: str | Path, **series: np.ndarray) -> None:
    """Refuse a bag whose signals hold NaN or infinity: the graph never publishes one."""
    for name, values in series.items():
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise BagError(
                f"bag {path}: {name} is {values[bad[0]]} in {bad.size} of {values.size} "
                "samples: the graph never publishes one, so the bag is not a faithful recording"
            )


#: The topics identification needs (what a real machine records).
TOPICS = (wire.REFERENCE_SHAPED, wire.MEASURED, wire.EFFORT)
#: How each topic identification reads is decoded (/plant/imu only if recorded).
_DECODERS: dict[str, Callable[[bytes], Any]] = {
    wire.REFERENCE_SHAPED: decode_joint_trajectory_point,
    wire.MEASURED: decode_joint_state,
    wire.EFFORT: decode_joint_state,
    wire.IMU: decode_imu,
}


class _Signals(NamedTuple):
    """Time (s from the first stamp), x1, effort, shaped reference and accelerometer."""

    t: np.ndarray
    x1: np.ndarray
    u: np.ndarray
    ref: np.ndarray
    accel: np.ndarray | None


def _read(path: str | Path) -> tuple[BagReader, dict[str, dict[int, Any]]]:
    """The bag and each topic identification reads, decoded by stamp (no /plant/imu: empty)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedBagWarning)
        reader = open_bag(path)
        missing = [topic for topic in TOPICS if topic not in reader.topics()]
        if missing:
            raise BagError(
                f"bag {path} lacks {', '.join(missing)}: identification needs " + ", ".join(TOPICS)
            )
        recorded = reader.topics()
        series = {
            topic: _series(reader, topic, decode) if topic in recorded else {}
            for topic, decode in _DECODERS.items()
        }
    return reader, series


def _joined(path: str | Path, series: dict[str, dict[int, Any]]) -> _Signals:
    """The signals at the stamps of both a measured state and an effort, where all are known."""
    measured, effort, shaped = (
        series[wire.MEASURED],
        series[wire.EFFORT],
        series[wire.REFERENCE_SHAPED],
    )
    stamps = np.array(sorted(set(measured) & set(effort)), dtype=np.int64)
    if stamps.size < 3:
        raise BagError(
            f"bag {path} holds {stamps.size} sample(s) with both the measured state and the "
            "effort: nothing to identify"
        )
    t = (stamps - stamps[0]) / wire.NS_PER_S
    x1 = np.array([_value(measured[s], "position", wire.MEASURED) for s in stamps])
    u = np.array([_value(effort[s], "effort", wire.EFFORT) for s in stamps])
    ref_stamps = np.array(sorted(shaped), dtype=np.int64)
    ref = _latest(
        ref_stamps,
        np.array([_value(shaped[s], "position", wire.REFERENCE_SHAPED) for s in ref_stamps]),
        stamps,
    )
    accel = None
    if imu := series[wire.IMU]:
        imu_stamps = np.array(sorted(imu), dtype=np.int64)
        values = np.array([imu[s].linear_acceleration[0] for s in imu_stamps])
        accel = _latest(imu_stamps, values, stamps)
    known = ~np.isnan(ref) & (np.ones_like(ref, bool) if accel is None else ~np.isnan(accel))
    return _Signals(
        t[known], x1[known], u[known], ref[known], None if accel is None else accel[known]
    )


def _on_grid(signals: _Signals, dt: float) -> _Signals:
    """The signals on a uniform grid of ``dt``: a realtime run's by interpolation."""
    t, x1, u, ref, accel = signals
    if not (t.size and np.any(np.abs(np.diff(t) - dt) > 1e-6 * dt)):
        return signals  # lockstep: already on the grid
    grid = t[0] + np.arange(0.0, t[-1] - t[0] + 0.5 * dt, dt)
    return _Signals(
        grid,
        np.interp(grid, t, x1),
        np.interp(grid, t, u),
        ref[np.clip(np.searchsorted(t, grid, side="right") - 1, 0, None)],
        None if accel is None else np.interp(grid, t, accel),
    )


def load_identification(path: str | Path) -> tuple[IdentificationSignals, Scenario]:
    """The signals identification needs from a bag, on the control period's grid.

    The controller's effort (/plant/effort, stamped with the state it answers) and the
    measured x1 (/plant/measured) are joined on their stamps; the shaped reference and
    the accelerometer (/plant/imu, if recorded) take the latest sample at each stamp. A
    realtime run's stamps are put on a uniform grid by interpolation. The bag's run
    information gives the actuator limit and the model of mass 1 (m1, k1, b1).
    """
    reader, series = _read(path)
    scenario, lacking = scenario_from(run_info(reader), path)
    if scenario is None:
        raise BagError(
            f"bag {path} cannot be identified: {lacking} (identification needs the actuator "
            "limit and the model of mass 1, m1_kg, k1_n_m and b1_n_s_m, that the graph stores)"
        )
    joined = _joined(path, series)
    _require_finite(path, x1=joined.x1, effort=joined.u, reference=joined.ref)
    t, x1, u, ref, accel = _on_grid(joined, scenario.dt_s)
    plant = scenario.plant
    signals = IdentificationSignals(
        t_s=t,
        shaped_pos=ref,
        effort=u,
        x1=x1,
        umax_n=scenario.umax_n,
        mass=MassModel(plant.m1_kg, plant.k1_n_m, plant.b1_n_s_m),
        imu=accel,
    )
    return signals, scenario
