"""The figure of `identify`: the quiet segments' spectra and the fit, the modes marked."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from shaped_control.commands._shared.plotting import pyplot
from shaped_control.core.identify import UNITS, Identification

#: The lowest relative power shown: the spectra's leakage floor says nothing below it.
FLOOR = 1e-6

#: Colours of the signals in the figure.
_COLOURS = {"effort": "tab:red", "x1": "tab:blue", "imu": "tab:green"}


def plot_identification(result: Identification, title: str, path: Path) -> Path:
    """The quiet segments' spectra (each signal) and the fit in time, the modes marked."""
    plt = pyplot()
    names = list(result.fit)
    fig, axes = plt.subplots(
        len(names) + 1, 1, figsize=(9, 2.4 * (len(names) + 1) + 1), constrained_layout=True
    )
    spectrum, *fits = axes
    for name in names:
        segments = result.fit[name]
        n = 8 * max(y.size for _, y, _ in segments)  # zero-padded: a smooth spectrum
        power = np.zeros(n // 2 + 1)
        for _, y, _ in segments:
            padded = np.zeros(n)
            padded[: y.size] = (y - np.mean(y)) * np.hanning(y.size)
            power += np.abs(np.fft.rfft(padded)) ** 2
        omega = 2 * np.pi * np.fft.rfftfreq(n, result.sample_s)
        peak = power[1:].max() if power[1:].size and power[1:].max() > 0 else 1.0
        spectrum.semilogy(omega[1:], power[1:] / peak, color=_COLOURS[name], label=name)
    _mark_modes(spectrum, result)
    low, high = result.band_rad_s
    shown = max((4.0 * mode.wn_rad_s for mode in result.modes), default=high)
    spectrum.set_xlim(0.0, min(high, shown))
    spectrum.set_ylim(FLOOR, 3.0)
    spectrum.axvspan(0.0, low, color="0.9",
                     label=f"not searched (< {low:.2f} rad/s: under two periods\n"
                     "in the longest quiet segment)")  # fmt: skip
    spectrum.set_xlabel("frequency [rad/s]")
    spectrum.set_ylabel("power (each signal\nto its peak)")
    spectrum.set_title(title)
    spectrum.legend(loc="upper right", fontsize="small")
    for ax, name in zip(fits, names, strict=True):
        for i, (t, y, model) in enumerate(result.fit[name]):
            ax.plot(t, y, color=_COLOURS[name], linewidth=0.8, label="data" if i == 0 else None)
            ax.plot(t, model, color="k", linewidth=0.6, linestyle=":",
                    label="fit" if i == 0 else None)  # fmt: skip
        ax.set_ylabel(f"{name} [{UNITS[name]}]")
        ax.set_xlabel("time [s] (quiet segments, filtered and decimated)")
        ax.legend(loc="upper right", fontsize="small")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _mark_modes(ax: Any, result: Identification) -> None:
    """A line per identified mode, its label in a row of its own: close modes never overlap."""
    kinds: set[str] = set()
    for index, mode in enumerate(sorted(result.modes, key=lambda m: m.wn_rad_s)):
        style = "-" if mode.kind == "structural" else "--"
        label = None if mode.kind in kinds else f"{mode.kind} mode (identified)"
        kinds.add(mode.kind)
        ax.axvline(mode.wn_rad_s, color="k", linestyle=style, linewidth=0.9, label=label)
        ax.annotate(
            f"{mode.kind} {mode.wn_rad_s:.2f} rad/s, zeta {mode.zeta:.3f}",
            (mode.wn_rad_s, 0.95 - 0.11 * index), xycoords=ax.get_xaxis_transform(),
            xytext=(3, 0), textcoords="offset points", fontsize=7, va="top", ha="left",
            bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "alpha": 0.8, "lw": 0},
        )  # fmt: skip
