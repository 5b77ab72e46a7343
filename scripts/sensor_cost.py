"""Sensors that hide the mode (issue 9, part 7): what noise and resolution on mass 1 cost.

For each scenario (default: the four ``config/*_noise.yaml`` and ``*_resolution.yaml``)
it runs, offline (the simulator equals the lockstep graph), the scenario and its twin with
an ideal sensor, and the same pair without the shaper: the shaper keeps cancelling the
mode it never measures, and the feedback turns the sensor's errors into effort. The effort's
cost is the RMS of its deviation from the ideal-sensor run (``core.sensor_cost``).

Writes ``<out>/<UTC>-sensor-cost/`` with ``report.md`` (the table), ``sensor_cost.png``
(effort with and without the sensor's errors, per scenario) and ``result.json``; prints
the table (``--markdown``: the README's; ``--json``: the numbers). Run it with the
project's environment: ``source scripts/env.sh; python scripts/sensor_cost.py``.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, NoReturn

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's package

from shaped_control.commands._shared.output import json_text
from shaped_control.commands._shared.run_folder import new_run_folder, unique_names
from shaped_control.config import resolve_run, scenario_path
from shaped_control.core.errors import ShapedControlError, require_non_negative
from shaped_control.core.metrics import DEFAULT_SETTLE_S, compare_metrics
from shaped_control.core.sensor_cost import SensorCost, sensor_cost
from shaped_control.core.shapers import design_shaper
from shaped_control.nodes.usage import report

DEFAULT_SCENARIOS = ("pid_zv_noise", "smc_zvd_noise", "pid_zv_resolution", "smc_zvd_resolution")


class _Parser(argparse.ArgumentParser):
    """Errors as one line, ``error: ...``, exit status 2."""

    def error(self, message: str) -> NoReturn:
        sys.exit(report(f"{message} (see {self.prog} --help)"))


def build_parser() -> argparse.ArgumentParser:
    """The script's options."""
    parser = _Parser(
        prog="sensor_cost.py",
        description=(
            "Run each scenario beside its twin with an ideal sensor on mass 1, with and "
            "without its shaper, and report what the sensor's noise or resolution costs: "
            "the RMS of the effort's deviation from the ideal-sensor run, and the residual "
            "vibration of the hidden mass in both."
        ),
    )
    parser.add_argument(
        "scenarios", nargs="*", default=list(DEFAULT_SCENARIOS),
        help="scenario names or params files (default: " + ", ".join(DEFAULT_SCENARIOS) + ")",
    )  # fmt: skip
    parser.add_argument(
        "--settle-s", type=float, default=DEFAULT_SETTLE_S, metavar="S",
        help=f"open the residual window S s after the shaper ends (default {DEFAULT_SETTLE_S})",
    )  # fmt: skip
    parser.add_argument("--out", default="runs", help="parent of the run folder (default: runs)")
    parser.add_argument("--json", action="store_true", help="print the numbers as JSON")
    parser.add_argument("--markdown", action="store_true", help="print the README's table")
    return parser


def _sensor_text(cost: SensorCost) -> str:
    s = cost.sensor
    noise = f"noise {1e6 * s.noise_pos_m:g} um / {1e3 * s.noise_vel_m_s:g} mm/s"
    steps = f"steps {1e3 * s.resolution_m:g} mm / {1e3 * s.resolution_m_s:g} mm/s"
    parts = [
        noise if s.noise_pos_m or s.noise_vel_m_s else "",
        steps if s.resolution_m or s.resolution_m_s else "",
    ]
    return ", ".join(p for p in parts if p) or "ideal"


def _row(name: str, shaped: SensorCost, unshaped: SensorCost, settle_s: float) -> dict[str, Any]:
    """One scenario's numbers: the effort's cost and the residual vibration (mm, N).

    The unshaped run's residual is measured in the shaped run's window (one footing).
    """
    runs = {"shaped": shaped.run.signals(), "unshaped": unshaped.run.signals()}
    unshaped_residual = compare_metrics(runs, settle_s)["unshaped"].residual.residual_vibration
    return {
        "scenario": name,
        "sensor": _sensor_text(shaped),
        "deviation_rms_n": shaped.deviation_rms_n,
        "deviation_peak_n": shaped.deviation_peak_n,
        "effort_rms_n": shaped.effort_rms_n,
        "ideal_effort_rms_n": shaped.ideal_effort_rms_n,
        "saturated_pct": 100.0 * shaped.metrics.effort.saturated_fraction,
        "ideal_saturated_pct": 100.0 * shaped.ideal_metrics.effort.saturated_fraction,
        "residual_mm": 1e3 * shaped.metrics.residual.residual_vibration,
        "ideal_residual_mm": 1e3 * shaped.ideal_metrics.residual.residual_vibration,
        "unshaped_residual_mm": 1e3 * unshaped_residual,
        "m1_rms_shaped_mm": 1e3 * shaped.metrics.m1.rms_error_shaped,
        "ideal_m1_rms_shaped_mm": 1e3 * shaped.ideal_metrics.m1.rms_error_shaped,
    }


_COLUMNS = (
    ("scenario", "scenario", "{}"),
    ("sensor", "sensor on m1", "{}"),
    ("deviation_rms_n", "effort deviation RMS [N]", "{:.3f}"),
    ("deviation_peak_n", "deviation peak [N]", "{:.2f}"),
    ("ideal_effort_rms_n", "effort RMS ideal [N]", "{:.2f}"),
    ("effort_rms_n", "effort RMS with sensor [N]", "{:.2f}"),
    ("ideal_saturated_pct", "saturated ideal [%]", "{:.2f}"),
    ("saturated_pct", "saturated with sensor [%]", "{:.2f}"),
    ("ideal_residual_mm", "residual ideal [mm]", "{:.2f}"),
    ("residual_mm", "residual with sensor [mm]", "{:.2f}"),
    ("unshaped_residual_mm", "residual unshaped, with sensor, same window [mm]", "{:.1f}"),
)


def table(rows: list[dict[str, Any]], markdown: bool) -> str:
    """The rows as a Markdown table or as aligned plain text."""
    cells = [[fmt.format(row[key]) for key, _, fmt in _COLUMNS] for row in rows]
    heads = [head for _, head, _ in _COLUMNS]
    if markdown:
        lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
        return "\n".join(lines + ["| " + " | ".join(c) + " |" for c in cells])
    label = max(len(h) for h in heads)
    widths = [max(12, *(len(value) for value in c)) for c in cells]
    # plain text: one line per quantity, one column per scenario
    return "\n".join(
        f"{head:<{label}}  " + "  ".join(c[i].rjust(w) for c, w in zip(cells, widths, strict=True))
        for i, head in enumerate(heads)
    )


def plot(costs: dict[str, SensorCost], path: Path) -> Path:
    """The effort with the sensor and with an ideal one, one panel per scenario."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(costs), 1, figsize=(9, 2.4 * len(costs)), squeeze=False,
                             sharex=True, constrained_layout=True)  # fmt: skip
    for ax, (name, cost) in zip(axes[:, 0], costs.items(), strict=True):
        ax.plot(cost.run.t_s, cost.run.effort_n, linewidth=0.5, label=_sensor_text(cost))
        ax.plot(cost.ideal_run.t_s, cost.ideal_run.effort_n, linewidth=0.9, label="ideal sensor")
        ax.set_ylabel("effort [N]")
        ax.set_title(f"{name}: effort deviation {cost.deviation_rms_n:.3f} N RMS", fontsize="small")
        ax.legend(loc="upper right", fontsize="x-small")
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> tuple[Path, list[dict[str, Any]]]:
    """Every scenario measured; the run folder written. Returns it and the rows."""
    require_non_negative("--settle-s", args.settle_s)
    paths = [scenario_path(name) for name in args.scenarios]
    scenarios = {
        stem: resolve_run([path]).scenario
        for stem, path in zip(unique_names(paths), paths, strict=True)
    }
    costs, rows = {}, []
    for index, (name, scenario) in enumerate(scenarios.items(), start=1):
        print(f"[{index}/{len(scenarios)}] {name}: with and without its sensor's errors, "
              "shaped and unshaped ...", file=sys.stderr, flush=True)  # fmt: skip
        costs[name] = sensor_cost(scenario, args.settle_s)
        unshaped = replace(scenario, shaper=design_shaper("none", 1.0, 0.0))
        rows.append(_row(name, costs[name], sensor_cost(unshaped, args.settle_s), args.settle_s))
    folder = new_run_folder(Path(args.out), "sensor-cost")
    figure = plot(costs, folder / "sensor_cost.png")
    (folder / "result.json").write_text(json_text({"settle_s": args.settle_s, "rows": rows}) + "\n")
    (folder / "report.md").write_text(
        "# What the sensor on mass 1 costs\n\n"
        f"Residual window opens {args.settle_s:g} s after the shaper; effort deviation: RMS of "
        "u - u_ideal over the run, against the same scenario with an ideal sensor.\n\n"
        + table(rows, markdown=True)
        + f"\n\n![effort]({figure.name})\n"
    )
    return folder, rows


def main(argv: list[str] | None = None) -> int:
    """Measure, write, print; exit status 2 with one line for bad input."""
    args = build_parser().parse_args(argv)
    try:
        folder, rows = run(args)
    except ShapedControlError as error:
        return report(error)
    if args.json:
        print(json_text({"folder": str(folder), "rows": rows}))
    else:
        print(table(rows, markdown=args.markdown))
        print(f"\nwritten: {folder}/ (report.md, sensor_cost.png, result.json)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
