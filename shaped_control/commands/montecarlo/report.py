"""The Monte Carlo study's text: the summary tables (Markdown) and rows.csv."""

from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from shaped_control.commands._shared.tables import markdown_table
from shaped_control.commands.montecarlo.compute import COLUMNS, PARAMETERS, QUANTILES, WORST_SHARE


def quantiles_table(types: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """Per shaper type, the residual vibration's quantiles (mm)."""
    header = ["shaper", "rows", *(_quantile_name(q) for q in QUANTILES), "mean"]
    rows = [
        [
            name,
            str(found["rows"]),
            *(f"{1e3 * found['quantiles'][f'{q:g}']:.3f}" for q in QUANTILES),
            f"{1e3 * found['mean']:.3f}",
        ]
        for name, found in types.items()
    ]
    return markdown_table(header, rows)


def _quantile_name(q: float) -> str:
    return "max" if q == 1.0 else f"p{100 * q:g}"


def drivers_table(types: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """Per shaper type and parameter: rank correlation, mean deviation of the worst rows."""
    header = ["shaper", *(f"{name} rho / worst" for name in PARAMETERS)]
    rows = [
        [
            name,
            *(
                f"{d['rank_correlation']:+.2f} / {100 * d['worst_mean_deviation']:+.1f} %"
                for d in (found["drivers"][p] for p in PARAMETERS)
            ),
        ]
        for name, found in types.items()
    ]
    return markdown_table(header, rows)


def summary_markdown(document: Mapping[str, Any], figures: list[Path]) -> str:
    """summary.md: the study, the residual's quantiles and the drivers of the worst cases."""
    study = document["study"]
    types = document["types"]
    lines = [
        f"# Monte Carlo study: {study['rows']} rows ({study['plants']} plants x "
        f"{len(types)} shaper types)",
        "",
        f"Base scenario {study['params_file']}; each of {', '.join(PARAMETERS)} drawn "
        f"uniformly within +-{100 * study['share']:g} % of nominal (seed {study['seed']}); "
        "the shapers designed for the nominal plant. "
        f"{study['rows']} rows in {study['wall_s']:.1f} s "
        f"({study['rows'] / max(study['wall_s'], 1e-9):.0f} rows/s, {study['workers']}).",
        "",
        "## Residual vibration of mass 2 (mm), per shaper type",
        "",
        *quantiles_table(types),
        "",
        "## What drives the worst cases",
        "",
        "Per parameter: Spearman's rank correlation with the residual (rho), then its mean "
        f"deviation from nominal over the worst {100 * WORST_SHARE:g} % of rows.",
        "",
        *drivers_table(types),
        "",
        *(f"![{path.stem}]({path.name})" for path in figures),
    ]
    return "\n".join(lines).rstrip() + "\n"


def write_rows_csv(path: Path, plants: np.ndarray, results: Mapping[str, np.ndarray]) -> None:
    """rows.csv: a row per plant and shaper type: the shaper, the plant, the COLUMNS."""
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["shaper", "plant", *PARAMETERS, *COLUMNS])
        for shaper, measured in results.items():
            for index, (plant, row) in enumerate(zip(plants, measured, strict=True)):
                writer.writerow(
                    [shaper, index, *map(repr, plant.tolist()), *map(repr, row.tolist())]
                )
