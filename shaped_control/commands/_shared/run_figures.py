"""The figures of a run, wherever it came from: paper-style tracking and effort panels."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from shaped_control.commands._shared.plotting import pyplot
from shaped_control.core.metrics import RunSignals


def plot_run(signals: RunSignals, title: str, path: Path) -> Path:
    """Figure like the paper's Figs. 6-9: tracking error of m1 and m2, and the effort.

    A middle panel adds m1 against the shaped reference: the feedback's own tracking,
    apart from the delay that the shaper adds to the move.
    """
    plt = pyplot()

    fig, (ax_err, ax_fb, ax_u) = plt.subplots(
        3, 1, figsize=(8, 7.5), sharex=True, constrained_layout=True,
        gridspec_kw={"height_ratios": [2, 1, 1.5]},
    )  # fmt: skip
    t = np.asarray(signals.t_s)
    ax_err.plot(t, 1e3 * (signals.x1 - signals.raw_pos), label="m1: x1 - xd")
    ax_err.plot(t, 1e3 * (signals.x2 - signals.raw_pos), label="m2: x2 - xd")
    ax_err.set_ylabel("error vs unshaped\nreference [mm]")
    ax_err.set_title(title)
    ax_err.legend(loc="upper right")
    feedback_error = 1e3 * (signals.x1 - signals.shaped_pos)
    ax_fb.plot(t, feedback_error, color="tab:green", label="x1 - shaped xd")
    ax_fb.set_ylabel("m1 vs shaped\nreference [mm]")
    ax_fb.legend(loc="upper right")
    ax_u.plot(t, signals.effort_n, color="tab:red", linewidth=0.8)
    ax_u.axhline(signals.umax_n, color="k", linestyle="--", linewidth=0.8)
    ax_u.axhline(-signals.umax_n, color="k", linestyle="--", linewidth=0.8)
    ax_u.set_ylabel("actuator effort [N]")
    ax_u.set_xlabel("time [s]")
    for ax in (ax_err, ax_fb, ax_u):
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_comparison(runs: Mapping[str, RunSignals], path: Path) -> Path:
    """All runs' error of m2 (the hidden mode) and effort on shared axes."""
    plt = pyplot()

    fig, (ax_m1, ax_m2, ax_u) = plt.subplots(
        3, 1, figsize=(9, 8), sharex=True, constrained_layout=True
    )
    for name, s in runs.items():
        ax_m1.plot(s.t_s, 1e3 * (s.x1 - s.raw_pos), label=name, linewidth=0.9)
        ax_m2.plot(s.t_s, 1e3 * (s.x2 - s.raw_pos), label=name, linewidth=0.9)
        ax_u.plot(s.t_s, s.effort_n, label=name, linewidth=0.7)
    ax_m1.set_ylabel("m1 error [mm]")
    ax_m2.set_ylabel("m2 error [mm]")
    ax_u.set_ylabel("effort [N]")
    ax_u.set_xlabel("time [s]")
    for ax in (ax_m1, ax_m2, ax_u):
        ax.grid(True, alpha=0.3)
    ax_m1.legend(loc="upper right", fontsize="small")
    ax_m1.set_title("Tracking error against the unshaped reference, and actuator effort")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
