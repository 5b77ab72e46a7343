"""The Monte Carlo study's data: random plants around the nominal, run in batches, reduced.

A study draws ``plants`` plants, each of the six plant parameters (both masses, springs and
dampers) scaled by its own factor, uniform in [1 - share, 1 + share) (numpy's PCG64 seeded
with the seed: reproducible), and runs every plant under each shaper type, the shaper
designed for the nominal plant. A row keeps the metrics of its run alone, reduced as the
batch runs (``simulate_metrics``: memory does not grow with the steps).

The worker is ``run_plants(base_files, overrides, plants, settle_s)``: plain, picklable,
module-level, imports its dependencies when called, so that ``-j`` worker processes or a
Dask cluster (``--scheduler``) can drive it as they drive the sweep's ``run_batch``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: The plant's parameters a study draws, as the parameter table names them.
PARAMETERS = ("m1_kg", "m2_kg", "k1_n_m", "k2_n_m", "b1_n_s_m", "b2_n_s_m")
#: What each row measures, in the order ``run_plants`` gives them.
COLUMNS = ("residual_vibration", "residual_deviation", "peak_effort_n", "saturated_fraction")
#: The column whose distribution the study reports.
RESIDUAL = "residual_vibration"
#: Plants per batch: wide enough to amortise the loop's per-step overhead, small enough to
#: balance the workers and show progress (a batch holds about 70 MB per thread).
BATCH_PLANTS = 500
#: The quantiles of the summary.
QUANTILES = (0.5, 0.9, 0.99, 0.999, 1.0)
#: The share of rows whose parameters the summary shows as the worst cases.
WORST_SHARE = 0.01


def run_plants(
    base_files: Sequence[str],
    overrides: Sequence[str],
    plants: Sequence[Sequence[float]],
    settle_s: float,
) -> list[tuple[float, ...]]:
    """Simulate each of ``plants`` (values of PARAMETERS) in the scenario of ``overrides``.

    One batch; for each plant the COLUMNS of its run alone (``simulate_metrics``).
    """
    import dataclasses  # noqa: PLC0415 (the worker imports its dependencies when called)

    from shaped_control.config import cli_override, resolve_run  # noqa: PLC0415 (the worker imports numpy here)
    from shaped_control.core.simulation import simulate_metrics  # noqa: PLC0415 (the worker imports numpy here)

    base = resolve_run(base_files, [cli_override(text) for text in overrides]).scenario
    scenarios = [
        dataclasses.replace(
            base, plant=dataclasses.replace(base.plant, **dict(zip(PARAMETERS, plant, strict=True)))
        )
        for plant in plants
    ]
    return [
        (
            m.residual.residual_vibration,
            m.residual.residual_deviation,
            m.effort.peak,
            m.effort.saturated_fraction,
        )
        for m in simulate_metrics(scenarios, settle_s=settle_s)
    ]


def draw_plants(nominal: Sequence[float], plants: int, share: float, seed: int) -> np.ndarray:
    """``plants`` rows of PARAMETERS: each nominal value times U[1 - share, 1 + share)."""
    rng = np.random.default_rng(seed)
    return np.asarray(nominal, dtype=float) * rng.uniform(
        1.0 - share, 1.0 + share, (plants, len(PARAMETERS))
    )


@dataclass(frozen=True)
class Job:
    """One batch of a study: a shaper type and the slice of the plants it runs."""

    shaper: str
    start: int
    stop: int


def jobs(shapers: Sequence[str], plants: int, batch: int = BATCH_PLANTS) -> list[Job]:
    """The study's batches: for each shaper type, the plants in slices of ``batch``."""
    return [
        Job(shaper, start, min(start + batch, plants))
        for shaper in shapers
        for start in range(0, plants, batch)
    ]


def ranks(values: np.ndarray) -> np.ndarray:
    """The rank of each value (0 for the smallest; ties in order: continuous draws)."""
    order = np.argsort(values, kind="stable")
    ranked = np.empty(len(values))
    ranked[order] = np.arange(len(values))
    return ranked


def rank_correlation(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation of x and y (NaN where one is constant)."""
    rx, ry = ranks(x), ranks(y)
    rx, ry = rx - rx.mean(), ry - ry.mean()
    scale = float(np.sqrt((rx * rx).sum() * (ry * ry).sum()))
    return float((rx * ry).sum() / scale) if scale > 0 else float("nan")


def type_summary(residual: np.ndarray, deviations: np.ndarray) -> dict[str, Any]:
    """One shaper type: the residual's quantiles, and what drives its worst cases.

    ``deviations`` (rows, PARAMETERS): each parameter's relative deviation from nominal.
    For each parameter: its rank correlation with the residual, and its mean deviation
    over the worst WORST_SHARE of rows (those with the largest residual).
    """
    finite = np.isfinite(residual)
    worst = np.argsort(residual, kind="stable")[-max(1, int(len(residual) * WORST_SHARE)) :]
    return {
        "rows": len(residual),
        "finite_rows": int(finite.sum()),
        "quantiles": {f"{q:g}": float(np.quantile(residual[finite], q)) for q in QUANTILES},
        "mean": float(residual[finite].mean()),
        "worst_rows": len(worst),
        "drivers": {
            name: {
                "rank_correlation": rank_correlation(deviations[finite, j], residual[finite]),
                "worst_mean_deviation": float(deviations[worst, j].mean()),
            }
            for j, name in enumerate(PARAMETERS)
        },
    }
