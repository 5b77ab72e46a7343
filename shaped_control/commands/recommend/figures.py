"""The figure of `recommend`: the worst V over the band against wn, with the impulses.

``plot_recommendation`` draws the worst V over an uncertainty band's dampings against wn,
the tolerance line, the band shaded and the recommended shaper's impulses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shaped_control.commands._shared.plotting import pyplot
from shaped_control.core.recommend import Band, Recommendation, band_curve
from shaped_control.core.shapers import Shaper


def band_frequencies(band: Band) -> np.ndarray:
    """Frequencies (rad/s) that show a band and a margin either side of it."""
    middle = band.wn_rad_s
    low = max(0.02 * middle, min(0.5 * middle, band.wn_low_rad_s - 0.25 * middle))
    high = max(1.5 * middle, band.wn_high_rad_s + 0.25 * middle)
    return np.linspace(low, high, 1500)


def plot_recommendation(
    recommendation: Recommendation, shapers: dict[str, Shaper], path: Path
) -> Path:
    """Worst V over the band's dampings against wn: the recommended shaper and the others.

    ``shapers`` maps each other candidate's label to its shaper (the best of its type).
    """
    plt = pyplot()
    band, level, dt_s = recommendation.band, recommendation.tolerance, recommendation.dt_s
    frequencies = band_frequencies(band)
    fig, (ax, ax_imp) = plt.subplots(
        2, 1, figsize=(9, 7.5), constrained_layout=True, gridspec_kw={"height_ratios": [3, 1]}
    )
    ax.axvspan(band.wn_low_rad_s, band.wn_high_rad_s, color="tab:green", alpha=0.12,
               label="uncertainty band")  # fmt: skip
    ax.axhline(100 * level, color="k", linestyle="--", linewidth=0.9, label="tolerance")
    for label, shaper in shapers.items():
        curve = band_curve(shaper, band, frequencies, dt_s)
        ax.plot(frequencies, 100 * curve, linewidth=0.8, alpha=0.7, label=label)
    best = band_curve(recommendation.shaper, band, frequencies, dt_s)
    ax.plot(frequencies, 100 * best, color="k", linewidth=2.2,
            label=f"recommended {recommendation.type}: {recommendation.duration_s:.3f} s, "
            f"worst V {100 * recommendation.worst_vibration:.2f} %")  # fmt: skip
    judged = "continuous time" if dt_s is None else f"realised at dt = {dt_s:g} s"
    ax.set_title(
        f"Worst V over zeta {band.zeta_low:g}..{band.zeta_high:g} ({judged}); "
        f"tolerance {100 * level:g} %"
    )
    ax.set_xlabel("natural frequency wn [rad/s]")
    ax.set_ylabel("residual vibration V [%]")
    ax.set_ylim(0, min(100.0, 500 * level))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="x-small")
    shaper = recommendation.shaper
    ax_imp.stem(shaper.times_s, shaper.amplitudes, basefmt=" ")
    ax_imp.set_xlabel("time [s]")
    ax_imp.set_ylabel("impulse amplitude")
    ax_imp.set_title(f"{recommendation.type} impulses ({len(shaper.amplitudes)})")
    ax_imp.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
