"""The figure of `shaper --plot`: several shapers' sensitivity curves, overlaid.

``plot_sensitivity_overlay`` overlays their curves in normalised frequency with their
durations and insensitivity bands in the legend.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from shaped_control.commands._shared.plotting import pyplot
from shaped_control.core.shapers import Shaper, insensitivity_band, sensitivity_curve

#: Normalised frequencies of the overlay: wn / design wn.
OVERLAY_RATIOS = np.linspace(0.02, 2.0, 1981)


def plot_sensitivity_overlay(shapers: Sequence[Shaper], level: float, path: Path) -> Path:
    """V (at each shaper's design damping) against wn / design wn, for every shaper.

    The legend gives each shaper's duration and its insensitivity band at V <= level.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 5.5), constrained_layout=True)
    for shaper in shapers:
        mode = shaper.modes[0]
        curve = sensitivity_curve(shaper, mode.zeta, OVERLAY_RATIOS)
        band = insensitivity_band(shaper, level)
        label = (
            f"{shaper.name.upper()}: {shaper.duration_s:.3f} s, V <= {100 * level:g} % for "
            f"{band.low_ratio:.3f}..{band.high_ratio:.3f} (width {band.width:.3f})"
        )
        ax.plot(OVERLAY_RATIOS, 100 * curve, label=label, linewidth=1.2)
    ax.axhline(100 * level, color="k", linestyle="--", linewidth=0.8, label="tolerance")
    first = shapers[0].modes[0]
    ax.set_title(
        f"Sensitivity of the shapers designed for wn = {first.wn_rad_s:g} rad/s, "
        f"zeta = {first.zeta:g}"
    )
    ax.set_xlabel("wn / design wn")
    ax.set_ylabel("residual vibration V [%]")
    ax.set_ylim(0, 100)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
