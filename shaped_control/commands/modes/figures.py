"""The figures of `modes`: the pole map and the responses of both masses."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shaped_control.commands._shared.plotting import pyplot
from shaped_control.commands.modes.compute import UNSHAPED, Study
from shaped_control.core.modes import REAL


def plot_poles(result: Study, path: Path) -> Path:
    plt = pyplot()
    from matplotlib.ticker import MaxNLocator  # noqa: PLC0415 (after pyplot: matplotlib is slow)

    fig, (ax_s, ax_z) = plt.subplots(
        1, 2, figsize=(12, 5.6), constrained_layout=True, gridspec_kw={"width_ratios": [1.7, 1]}
    )
    shaped = [m for m in result.modes if m.kind != REAL] + [
        m for m in result.modes if m.kind == REAL and m.wn_rad_s < 50.0
    ]
    reach = 1.2 * max([m.wn_rad_s for m in shaped] + [m.wn_rad_s for m in result.plant_modes])
    for label, modes, marker in (
        ("closed loop (exact, discrete)", result.modes, "x"),
        ("closed loop (continuous)", result.continuous, "+"),
        ("plant alone", result.plant_modes, "o"),
    ):
        poles = [m.pole for m in modes if abs(m.pole) <= reach]
        poles += [p.conjugate() for p in poles if p.imag > 0.0]
        hollow = {"facecolors": "none", "edgecolors": "tab:gray"} if marker == "o" else {}
        ax_s.scatter(
            [p.real for p in poles], [p.imag for p in poles], marker=marker, label=label, s=60,
            **hollow,
        )  # fmt: skip
    for m in shaped:
        if abs(m.pole) <= reach:
            ax_s.annotate(f"{m.kind}\n{m.wn_rad_s:.2f} rad/s, zeta {m.zeta:.3f}",
                          (m.pole.real, m.pole.imag), textcoords="offset points", xytext=(6, 4),
                          fontsize="small")  # fmt: skip
    ax_s.margins(x=0.08, y=0.12)  # room for the labels
    ax_s.axvline(0.0, color="k", linewidth=0.6)
    ax_s.axhline(0.0, color="k", linewidth=0.6)
    ax_s.set_xlabel("Re s [1/s]")
    ax_s.set_ylabel("Im s [rad/s]")
    ax_s.set_title(f"s-plane, |s| <= {reach:.0f} rad/s")
    ax_s.legend(loc="lower left", fontsize="small")
    circle = np.exp(1j * np.linspace(0.0, 2.0 * np.pi, 400))
    ax_z.plot(circle.real, circle.imag, color="k", linewidth=0.6)
    values = [m.z for m in result.modes if m.z is not None]
    values += [z.conjugate() for z in values if z.imag > 0.0]
    ax_z.scatter([z.real for z in values], [z.imag for z in values], marker="x", s=60)
    low = min(z.real for z in values)
    high = max([z.real for z in values] + [1.0])
    half = max(0.5 * (high - low), *(abs(z.imag) for z in values)) * 1.15 + 5e-4
    middle = 0.5 * (low + high)
    ax_z.set_xlim(middle - half, middle + half)  # a square view: no sliver of a panel
    ax_z.set_ylim(-half, half)
    for axis in (ax_z.xaxis, ax_z.yaxis):
        axis.set_major_locator(MaxNLocator(4))
    ax_z.tick_params(axis="x", labelrotation=30)
    ax_z.set_box_aspect(1.0)  # equal scales: the limits are square
    ax_z.set_xlabel("Re z")
    ax_z.set_ylabel("Im z")
    ax_z.set_title(
        f"z-plane (unit circle):\nthe loop's eigenvalues at dt = {result.run.scenario.dt_s:g} s"
    )
    for ax in (ax_s, ax_z):
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_responses(result: Study, path: Path) -> Path:
    plt = pyplot()

    fig, axes = plt.subplots(3, 2, figsize=(12, 8.5), sharex="col", constrained_layout=True)
    start, end = next(iter(result.metrics.values())).residual.window_s
    rows = (
        ("deflection x2 - x1 [mm]", lambda s: s.x2 - s.x1),
        ("m2 (tool): x2 - raw ref [mm]", lambda s: s.x2 - s.raw_pos),
        ("m1: x1 - raw ref [mm]", lambda s: s.x1 - s.raw_pos),
    )
    for row, (label, value) in enumerate(rows):
        for name, s in result.signals.items():
            y = 1e3 * value(s)
            style = {"linewidth": 0.9, "label": name}
            if name == UNSHAPED:
                style.update(color="tab:gray", alpha=0.5)
            axes[row, 0].plot(s.t_s, y, **style)
            if name != UNSHAPED:
                inside = (s.t_s >= start) & (s.t_s <= end)
                axes[row, 1].plot(s.t_s[inside], y[inside], **style)
        axes[row, 0].axvspan(start, end, color="tab:green", alpha=0.08)
        for ax in axes[row]:
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
    axes[0, 0].set_title("whole run (shaded: the shared residual window)")
    axes[0, 1].set_title(f"residual window {start:.2f} to {end:.2f} s (shaped designs)")
    axes[0, 0].legend(loc="upper right", fontsize="small")
    axes[0, 1].legend(loc="upper right", fontsize="small")
    for ax in axes[2]:
        ax.set_xlabel("time [s]")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
