"""The Monte Carlo study's figure: the residual vibration's CDF per shaper type."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from shaped_control.commands._shared.plotting import pyplot


def cdf_figure(residuals: Mapping[str, np.ndarray], share: float, path: Path) -> Path:
    """cdf.png: for each shaper type, the share of plants at or below each residual."""
    plt = pyplot()
    figure, axes = plt.subplots(figsize=(7.5, 4.5))
    for name, residual in residuals.items():
        values = np.sort(1e3 * residual[np.isfinite(residual)])
        if values.size:
            fraction = np.arange(1, values.size + 1) / values.size
            axes.step(values, fraction, where="post", label=f"{name} ({values.size} plants)")
    axes.set_xscale("log")
    axes.set_xlabel("residual vibration of mass 2, max |x2 - x1| (mm)")
    axes.set_ylabel("share of plants at or below")
    axes.set_title(f"Residual vibration over random plants (each parameter +-{100 * share:g} %)")
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(loc="lower right")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path
