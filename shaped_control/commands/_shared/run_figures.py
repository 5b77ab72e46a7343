"""The figures of a run, wherever it came from: deflection, tracking and effort panels.

Every figure shows the quantity the reports name: the deflection x2 - x1 of the hidden
mode, with the residual window it is measured in shaded and zoomed on. Runs are compared
each against its own shaped reference, so that a longer shaper is not shown as a worse
one for its delay alone.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from shaped_control.commands._shared.plotting import pyplot
from shaped_control.core.controllers import PIDGains
from shaped_control.core.metrics import (
    WINDOW_SLACK_S,
    Metrics,
    RunSignals,
    compare_metrics,
    compute_metrics,
    deflection,
)
from shaped_control.core.plant import TwoMassParams
from shaped_control.core.scenario import Scenario

#: The span of the effort's moving peak (s): 1 ms spikes become a readable band.
ENVELOPE_S = 0.05

#: What the shaded span of every time panel is.
WINDOW_LABEL = "residual window"


def scenario_title(name: str, scenario: Scenario, overrides: Iterable[str] = ()) -> str:
    """What was run: the name, any ``-p`` overrides, the shaper, the controller, plant changes."""
    given = ", ".join(overrides)
    shaper = scenario.shaper
    modes = ", ".join(f"{m.wn_rad_s:.3g} rad/s" for m in shaper.modes)
    shaped = "unshaped" if len(shaper.amplitudes) == 1 else f"{shaper.name.upper()} shaper"
    if modes and shaped != "unshaped":
        shaped += f" ({modes})"
    controller = "PID" if isinstance(scenario.controller, PIDGains) else "SMC"
    default = TwoMassParams()
    changed = [
        f"{f.name} {getattr(scenario.plant, f.name):g}"
        for f in fields(TwoMassParams)
        if getattr(scenario.plant, f.name) != getattr(default, f.name)
    ]
    plant = f"; plant {', '.join(changed)}" if changed else ""
    return f"{name}{f' with {given}' if given else ''}: {shaped}, {controller}{plant}"


def _shade(ax: Any, window_s: tuple[float, float], label: str | None = None) -> None:
    """The residual window as a green span (labelled once for the legend)."""
    ax.axvspan(*window_s, color="tab:green", alpha=0.1, label=label)


def _inside(signals: RunSignals, window_s: tuple[float, float]) -> np.ndarray:
    """The samples in the window, as the metrics take them."""
    start, end = window_s
    return (signals.t_s >= start - WINDOW_SLACK_S) & (signals.t_s <= end + WINDOW_SLACK_S)


def _zoom(ax: Any, runs: Mapping[str, RunSignals], window_s: tuple[float, float]) -> None:
    """|x2 - x1| in the window on a log scale, each run's largest (its residual) dashed."""
    from matplotlib.ticker import NullFormatter  # noqa: PLC0415 (loaded with pyplot already)

    largest = []
    for index, (name, s) in enumerate(runs.items()):
        colour = f"C{index}"
        inside = _inside(s, window_s)
        magnitude = 1e3 * deflection(s.x1[inside], s.x2[inside])
        largest.append(float(np.max(magnitude)))
        ax.semilogy(s.t_s[inside], magnitude, color=colour, linewidth=0.8,
                    label=f"{name}: {largest[-1]:.3g} mm")  # fmt: skip
        ax.axhline(largest[-1], color=colour, linestyle="--", linewidth=0.8)
    ax.set_ylim(max(min(largest), 1e-9) / 100.0, 2.0 * max(largest))
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_xlim(*window_s)
    ax.set_title(f"zoom on the {WINDOW_LABEL}, {window_s[0]:.2f} to {window_s[1]:.2f} s\n"
                 "(dashed: each run's largest, its residual)", fontsize="medium")  # fmt: skip
    ax.set_ylabel("|x2 - x1| [mm]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="lower left", fontsize="small")


def envelope(signals: RunSignals, span_s: float = ENVELOPE_S) -> np.ndarray:
    """The effort's largest magnitude over the ``span_s`` around each sample (N)."""
    magnitude = np.abs(np.asarray(signals.effort_n, dtype=float))
    steps = np.diff(signals.t_s)
    width = round(span_s / float(np.median(steps))) if steps.size else 1
    if width <= 1 or magnitude.size < width:
        return magnitude
    half = width // 2
    padded = np.pad(magnitude, (half, width - 1 - half), mode="edge")
    return np.lib.stride_tricks.sliding_window_view(padded, width).max(axis=1)


def _effort(ax: Any, runs: Mapping[str, RunSignals]) -> None:
    """Each run's moving peak |effort| (thin, translucent) and the actuator limit."""
    for index, (name, s) in enumerate(runs.items()):
        ax.plot(s.t_s, envelope(s), color=f"C{index}", linewidth=0.8, alpha=0.8, label=name)
    umax = max(s.umax_n for s in runs.values())
    ax.axhline(umax, color="k", linestyle="--", linewidth=0.8, label=f"limit {umax:g} N")
    ax.set_ylim(0.0, 1.1 * umax)
    ax.set_ylabel(f"|effort|, peak over\n{1e3 * ENVELOPE_S:g} ms [N]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper right", fontsize="small", ncols=2)


def plot_run(
    signals: RunSignals, title: str, path: Path, window_s: tuple[float, float] | None = None
) -> Path:
    """One run: tracking error of both masses, m1's own tracking, deflection, effort.

    ``window_s``: the residual window its report gives (default: the run's own, alone).
    """
    plt = pyplot()
    window = compute_metrics(signals).residual.window_s if window_s is None else window_s
    fig = plt.figure(figsize=(10, 9), constrained_layout=True)
    axes = fig.subplot_mosaic(
        [["err", "err"], ["fb", "fb"], ["defl", "zoom"], ["u", "u"]],
        gridspec_kw={"height_ratios": [1.6, 1, 1.4, 1.2]},
    )
    for key in ("fb", "defl", "u"):
        axes[key].sharex(axes["err"])
    t = np.asarray(signals.t_s)
    axes["err"].plot(t, 1e3 * (signals.x1 - signals.raw_pos), label="m1: x1 - xd")
    axes["err"].plot(t, 1e3 * (signals.x2 - signals.raw_pos), label="m2: x2 - xd")
    axes["err"].set_ylabel("error vs unshaped\nreference [mm]")
    axes["err"].set_title(title)
    axes["fb"].plot(t, 1e3 * (signals.x1 - signals.shaped_pos), color="tab:green",
                    label="m1: x1 - shaped xd")  # fmt: skip
    axes["fb"].set_ylabel("m1 vs shaped\nreference [mm]")
    axes["defl"].plot(t, 1e3 * (signals.x2 - signals.x1), color="tab:purple", linewidth=0.8,
                      label="x2 - x1")  # fmt: skip
    axes["defl"].set_ylabel("deflection\nx2 - x1 [mm]")
    axes["defl"].set_xlabel("time [s]")
    _zoom(axes["zoom"], {"residual": signals}, window)
    _effort(axes["u"], {"|effort|": signals})
    return _finish(fig, axes, ("err", "fb", "defl"), window, path)


def plot_comparison(
    runs: Mapping[str, RunSignals],
    path: Path,
    metrics: Mapping[str, Metrics] | None = None,
    title: str = "Compared runs",
) -> Path:
    """All runs on shared axes: the deflection in the shared window, own tracking, effort.

    ``metrics``: the runs' metrics in the window their report shares (default: compared
    with the default settle time). m2 is plotted against each run's own shaped
    reference, so a shaper's delay is not counted as its error.
    """
    plt = pyplot()
    shared = compare_metrics(runs) if metrics is None else metrics
    window = next(iter(shared.values())).residual.window_s
    fig = plt.figure(figsize=(12, 9), constrained_layout=True)
    axes = fig.subplot_mosaic(
        [["defl", "zoom"], ["m2", "m2"], ["u", "u"]],
        gridspec_kw={"height_ratios": [1.5, 1, 1], "width_ratios": [1.4, 1]},
    )
    for key in ("m2", "u"):
        axes[key].sharex(axes["defl"])
    for index, (name, s) in enumerate(runs.items()):
        style = {"color": f"C{index}", "linewidth": 0.8, "label": name}
        axes["defl"].plot(s.t_s, 1e3 * (s.x2 - s.x1), **style)
        axes["m2"].plot(s.t_s, 1e3 * (s.x2 - s.shaped_pos), **style)
    axes["defl"].set_ylabel("deflection x2 - x1 [mm]")
    axes["defl"].set_xlabel("time [s]")
    fig.suptitle(title)  # the figure's, not an axis': a long title is not clipped
    axes["defl"].set_title("deflection of m2, the residual window shaded")
    axes["m2"].set_ylabel("m2 vs its own shaped\nreference x2 - xs [mm]")
    _zoom(axes["zoom"], runs, window)
    _effort(axes["u"], runs)
    return _finish(fig, axes, ("defl", "m2"), window, path)


def _finish(
    fig: Any,
    axes: Mapping[str, Any],
    shaded: Sequence[str],
    window: tuple[float, float],
    path: Path,
) -> Path:
    """Shade the residual window on ``shaded`` (with their legends), grid every axis, save."""
    for key in shaded:
        _shade(axes[key], window, WINDOW_LABEL)
        axes[key].legend(loc="upper right", fontsize="small")
    for ax in axes.values():
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    pyplot().close(fig)
    return path
