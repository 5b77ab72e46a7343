"""The figure of `tune-pid`: response, force, convergence and the cost landscape."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shaped_control.commands._shared.plotting import pyplot
from shaped_control.commands.tune_pid.report import gains_text
from shaped_control.core.tuning import (
    GAIN_BOUNDS,
    TuningProblem,
    TuningResult,
)


def plot_tuning(problem: TuningProblem, result: TuningResult, path: Path) -> Path:
    """Response and force of both gain sets on the model, convergence, cost landscape."""
    plt = pyplot()

    traces = problem.evaluate(np.array([result.baseline, result.gains]), record=True)
    assert traces.x1 is not None and traces.command_n is not None
    t, xd = problem.t_s, problem.reference[:, 0]
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    (ax_e, ax_c), (ax_u, ax_l) = axes
    for column, label in enumerate(("baseline", "tuned")):
        ax_e.plot(t, 1e3 * (traces.x1[:, column] - xd), label=label, linewidth=0.9)
        ax_u.plot(t, traces.command_n[:, column], label=label, linewidth=0.8)
    for sign in (1, -1):
        ax_u.axhline(sign * result.umax_n, color="k", linestyle="--", linewidth=0.8)
    ax_e.set_ylabel(f"x1 - xd on the {problem.model.value} model [mm]")
    ax_e.set_title("Tracking error (the integrand of eq. 7)")
    ax_u.set_ylabel("force F [N] (limit dashed)")
    ax_u.set_xlabel("time [s]")
    for start in result.starts:
        ax_c.semilogy(start.history, marker=".", label=gains_text(start.start))
    ax_c.set_xlabel("SLSQP iteration")
    ax_c.set_ylabel("cost J [m^2 s]")
    ax_c.set_title("J at each SLSQP iterate (below the optimum: the limit broken)")
    ax_c.legend(fontsize="x-small")
    feasible = result.sample_peak_n <= result.umax_n
    cost = np.log10(np.clip(result.sample_cost, 1e-300, 1e300))
    points = ax_l.scatter(result.samples[feasible, 0], result.samples[feasible, 2],
                          c=cost[feasible], s=12, cmap="viridis")  # fmt: skip
    ax_l.scatter(result.samples[~feasible, 0], result.samples[~feasible, 2], marker="x", s=8,
                 color="0.7", label=f"peak > {result.umax_n:g} N")  # fmt: skip
    ax_l.plot(*result.baseline[::2], "s", color="tab:orange", label="baseline")
    ax_l.plot(*result.gains[::2], "*", color="tab:red", markersize=14, label="optimum")
    ax_l.set_xscale("log")
    ax_l.set_yscale("log")
    ax_l.set_xlim(*GAIN_BOUNDS[0])
    ax_l.set_ylim(*GAIN_BOUNDS[2])
    ax_l.set_xlabel("kp [N/m]")
    ax_l.set_ylabel("kd [N s/m]")
    ax_l.set_title("Global sample (all ki): cost where the force limit holds")
    ax_l.legend(fontsize="x-small", loc="lower right")
    fig.colorbar(points, ax=ax_l, label="log10 J [m^2 s]")
    for ax in (ax_e, ax_u, ax_c, ax_l):
        ax.grid(True, alpha=0.3)
    ax_e.legend(fontsize="small")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
