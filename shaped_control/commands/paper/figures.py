"""The figures of `shaped-control paper`, in the manner of the paper's Figs. 6-12.

Figs. 6-8 and 12 show the tracking error of m1 and m2 for each case; Fig. 9 the SMC's
actuator effort; Figs. 10-11 the tracking error at the ends of Table II. Here each also
shows what the paper's figures leave out: m1 against the shaped reference (the
feedback's own tracking, apart from the shaper's delay) and the controller's command
before the actuator clamps it. The lambda study plots the metrics over lambda.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shaped_control.commands._shared.plotting import pyplot
from shaped_control.commands.paper.claims import PAPER_UMAX_N
from shaped_control.core.metrics import Metrics, RunSignals

#: Table II's ends by the parameter varied: (row title, low end, high end).
TABLE_II_ROWS = (
    ("m1 = 2 and 8 kg (Fig. 11)", "smc_zvd_m1_2kg", "smc_zvd_m1_8kg"),
    ("k1 = 1 and 10 N/m (Fig. 10)", "smc_zvd_k1_1", "smc_zvd_k1_10"),
    ("b1 = 0.5 and 1.3 N s/m", "smc_zvd_b1_0_5", "smc_zvd_b1_1_3"),
)


def _save(fig: Any, path: Path) -> Path:
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=100)
    pyplot().close(fig)
    return path


def tracking_figure(runs: Mapping[str, RunSignals], title: str, path: Path) -> Path:
    """One row per run: m1's and m2's errors against the unshaped reference (Figs. 6-8, 12).

    Dashed: m1's against the shaped reference.
    """
    plt = pyplot()
    fig, axes = plt.subplots(
        len(runs), 1, figsize=(8, 2.3 * len(runs) + 0.6), sharex=True, squeeze=False,
        constrained_layout=True,
    )  # fmt: skip
    for ax, (name, s) in zip(axes[:, 0], runs.items(), strict=True):
        ax.plot(s.t_s, 1e3 * (s.x1 - s.raw_pos), label="m1: x1 - xd", linewidth=0.9)
        ax.plot(s.t_s, 1e3 * (s.x2 - s.raw_pos), label="m2: x2 - xd", linewidth=0.9)
        ax.plot(s.t_s, 1e3 * (s.x1 - s.shaped_pos), "--", color="tab:green",
                label="m1 vs shaped xd", linewidth=0.9)  # fmt: skip
        ax.set_ylabel(f"{name}\nerror [mm]")
    axes[0, 0].set_title(title)
    axes[0, 0].legend(loc="upper right", fontsize="small")
    axes[-1, 0].set_xlabel("time [s]")
    return _save(fig, path)


def effort_figure(runs: Mapping[str, RunSignals], title: str, path: Path) -> Path:
    """One row per run: the effort applied and the command before the clamp (Fig. 9).

    The command's axis is symmetric-logarithmic beyond the limit: it peaks in the
    thousands of newtons where the applied effort sits at the limit.
    """
    plt = pyplot()
    from matplotlib.ticker import (  # noqa: PLC0415 (matplotlib: figures only, on use)
        FuncFormatter,
        NullLocator,
    )

    fig, axes = plt.subplots(
        len(runs), 1, figsize=(8, 2.3 * len(runs) + 0.6), sharex=True, squeeze=False,
        constrained_layout=True,
    )  # fmt: skip
    for ax, (name, s) in zip(axes[:, 0], runs.items(), strict=True):
        if s.command_n is not None:
            ax.plot(s.t_s, s.command_n, color="tab:gray", linewidth=0.6,
                    label="command before the clamp")  # fmt: skip
        ax.plot(s.t_s, s.effort_n, color="tab:red", linewidth=0.9, label="effort applied")
        for sign in (1, -1):
            ax.axhline(sign * PAPER_UMAX_N, color="k", linestyle="--", linewidth=0.8)
        ax.set_yscale("symlog", linthresh=PAPER_UMAX_N)
        ax.set_yticks(_force_ticks(s))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
        ax.yaxis.set_minor_locator(NullLocator())
        ax.set_ylabel(f"{name}\nforce [N]")
    axes[0, 0].set_title(title)
    axes[0, 0].legend(loc="upper right", fontsize="small")
    axes[-1, 0].set_xlabel("time [s]")
    return _save(fig, path)


def _force_ticks(s: RunSignals) -> list[float]:
    """0, the limit, and the decades above it up to the largest force of the run."""
    largest = float(np.max(np.abs(s.command_n if s.command_n is not None else s.effort_n)))
    decades = [10.0**k for k in range(3, 7) if 10.0**k <= 10.0 * largest]
    above = [PAPER_UMAX_N, *decades]
    return sorted([*(-f for f in above), 0.0, *above])


def table2_figure(runs: Mapping[str, RunSignals], nominal: str, path: Path) -> Path:
    """Figs. 10-11: the error of m1 and of m2 at both ends of each Table II range."""
    plt = pyplot()
    rows = [row for row in TABLE_II_ROWS if row[1] in runs and row[2] in runs]
    fig, axes = plt.subplots(
        len(rows), 2, figsize=(11, 2.5 * len(rows) + 0.6), sharex=True, squeeze=False,
        constrained_layout=True,
    )  # fmt: skip
    for (title, low, high), (ax1, ax2) in zip(rows, axes, strict=True):
        for name, style in ((nominal, "k-"), (low, "-"), (high, "-")):
            s = runs[name]
            ax1.plot(s.t_s, 1e3 * (s.x1 - s.raw_pos), style, label=name, linewidth=0.8)
            ax2.plot(s.t_s, 1e3 * (s.x2 - s.raw_pos), style, label=name, linewidth=0.8)
        ax1.set_ylabel(f"{title}\nm1 error [mm]", fontsize="small")
        ax2.set_ylabel("m2 error [mm]")
        ax1.legend(loc="upper right", fontsize="x-small")
    axes[0, 0].set_title("SMC + ZVD, plant varied over Table II: m1 (x1 - xd)")
    axes[0, 1].set_title("m2 (x2 - xd)")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    return _save(fig, path)


def lambda_figure(metrics: Mapping[str, Metrics], lambdas: Mapping[str, float], path: Path) -> Path:
    """The unshaped SMC over lambda: tracking errors and residual deflection.

    Beside them, the peaks of the command and of the effort against the limit.
    """
    plt = pyplot()
    order = sorted(metrics, key=lambda name: lambdas[name])
    lam = np.array([lambdas[name] for name in order])
    fig, (ax_e, ax_u) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for label, get in (
        ("m1 rms error", lambda m: m.m1.rms_error),
        ("m2 rms error", lambda m: m.m2.rms_error),
        ("m2 residual deflection |x2-x1|", lambda m: m.residual.residual_vibration),
    ):
        ax_e.plot(lam, [1e3 * get(metrics[n]) for n in order], "o-", label=label)
    ax_e.set_xscale("log")
    ax_e.set_xlabel("lambda [1/s]")
    ax_e.set_ylabel("[mm]")
    ax_e.set_title("Unshaped SMC: tracking and residual vibration")
    ax_e.legend(fontsize="small")
    commands = [metrics[n].effort.peak_command for n in order]
    if all(c is not None for c in commands):
        ax_u.plot(lam, commands, "o-", color="tab:gray", label="peak command before the clamp")
    ax_u.plot(lam, [metrics[n].effort.peak for n in order], "o-", color="tab:red",
              label="peak effort applied")  # fmt: skip
    ax_u.axhline(PAPER_UMAX_N, color="k", linestyle="--", linewidth=0.8, label="limit 75 N")
    ax_u.set_xscale("log")
    ax_u.set_yscale("log")
    ax_u.set_xlabel("lambda [1/s]")
    ax_u.set_ylabel("[N]")
    ax_u.set_title("Actuator: what the law asks and what is applied")
    ax_u.legend(fontsize="small")
    return _save(fig, path)


def write_figures(
    folder: Path,
    signals: Mapping[str, RunSignals],
    metrics: Mapping[str, Mapping[str, Metrics]],
    lambdas: Mapping[str, float],
) -> list[tuple[str, Path]]:
    """The figures of the groups that ran, as (caption, file) in the report's order."""
    figures: list[tuple[str, Path]] = []

    def pick(names: Sequence[str]) -> dict[str, RunSignals]:
        return {name: signals[name] for name in names}

    if "pid" in metrics:
        caption = "Figs. 6-7: PID tracking error without shaping, with ZV and with ZVD"
        runs = pick(list(metrics["pid"]))
        figures.append((caption, tracking_figure(runs, caption, folder / "fig6-7_pid.png")))
    if "smc" in metrics:
        runs = pick(list(metrics["smc"]))
        caption = "Figs. 8 and 12: SMC tracking error without shaping, with ZV and with ZVD"
        figures.append((caption, tracking_figure(runs, caption, folder / "fig8-12_smc.png")))
        caption = "Fig. 9: SMC actuator effort applied, and the command before the clamp"
        figures.append((caption, effort_figure(runs, caption, folder / "fig9_smc_effort.png")))
    if "shaped" in metrics:
        caption = "Figs. 7-8: the paper's two results, PID + ZV and SMC + ZVD"
        runs = pick(list(metrics["shaped"]))
        figures.append((caption, tracking_figure(runs, caption, folder / "fig7-8_shaped.png")))
    if "table2" in metrics:
        caption = "Figs. 10-11: SMC + ZVD at the ends of Table II"
        path = table2_figure(pick(list(metrics["table2"])), "smc_zvd", folder / "fig10-11.png")
        figures.append((caption, path))
    if "lambda" in metrics:
        caption = "Lambda study: the unshaped SMC over lambda (Sec. V)"
        path = lambda_figure(metrics["lambda"], lambdas, folder / "lambda_study.png")
        figures.append((caption, path))
    return figures
