"""`shaped-control modes`: the closed loop's modes, a multi-mode shaper for them, what it buys.

The modes come from ``core.modes`` (the exact discrete-time loop of the scenario's plant
and controller). Four shapers are then simulated side by side and measured in one shared
residual window (``core.metrics.compare_metrics``): none, the scenario's own mode with the
chosen type, the closed loop's structural mode alone, and the multi-mode design (the
structural mode convolved with the loop's own pole pairs). A run folder gets the report
(Markdown), the pole map and the responses of both masses (PNG) and the JSON; ``--write``
writes a params file of the multi-mode design that the graph, the nodes and
``--params-file`` take.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from shaped_control import __version__
from shaped_control.config import RunConfig, cli_override, resolve_run, scenario_path
from shaped_control.core.controllers import PIDGains
from shaped_control.core.errors import ConfigError, require_non_negative
from shaped_control.core.metrics import DEFAULT_SETTLE_S, Metrics, RunSignals
from shaped_control.core.modes import REAL, ClosedLoopMode
from shaped_control.core.parameters import NODES, PARAMETERS, WILDCARD, ParamValue
from shaped_control.core.shapers import SHAPERS

#: What ``--write`` designs: the structural mode and the loop's pairs, or the former alone.
DESIGNS = {"closed-loop": True, "structural": False}
UNSHAPED, MULTI = "unshaped", "multi_mode"
_SHARED = tuple(spec.name for spec in PARAMETERS if spec.shared)
_SHAPER_TYPES = tuple(name for name in SHAPERS if name != "none")


def register(sub: Any) -> None:
    """Add the ``modes`` subcommand to the CLI's subparsers ``sub``."""
    parser = sub.add_parser(
        "modes",
        help="the closed loop's modes, a multi-mode shaper for them and what it buys",
        description=(
            "Compute the closed-loop poles of the plant with the scenario's controller (the "
            "exact discrete-time loop at the control period, s = ln(z)/dt; the SMC linearised "
            "inside its boundary layer at the target): frequency, damping and the mode shape "
            "on each mass. Then simulate unshaped, the scenario's mode, the closed-loop "
            "structural mode and the multi-mode design (structural mode convolved with the "
            "loop's own pole pairs), measure them in one shared residual window, and write a "
            "report (Markdown, pole map, responses of both masses, JSON) into a run folder."
        ),
    )
    parser.add_argument(
        "--params-file", metavar="SCENARIO",
        help="scenario name or ROS 2 params file (default: the parameter table's defaults, "
        "the paper's PID + ZV)",
    )  # fmt: skip
    parser.add_argument(
        "-p", "--param", action="append", default=[], metavar="NODE.NAME=VALUE",
        help="override a parameter, e.g. -p controller.kp=300 (repeatable)",
    )  # fmt: skip
    parser.add_argument(
        "--type", default="zv", choices=_SHAPER_TYPES, metavar="TYPE",
        help="shaper type of every mode designed (default zv; one of "
        + ", ".join(_SHAPER_TYPES) + ")",
    )  # fmt: skip
    parser.add_argument(
        "--write", metavar="FILE",
        help="write a params file (.yaml) of the scenario with the design of --modes",
    )  # fmt: skip
    parser.add_argument(
        "--modes", choices=tuple(DESIGNS), metavar="WHICH",
        help="what --write designs: closed-loop (the structural mode and the loop's own "
        "pairs) or structural (that mode alone)",
    )  # fmt: skip
    parser.add_argument(
        "--out", default="runs", help="parent folder of the run folder (default: runs)"
    )
    parser.add_argument(
        "--settle-s", type=float, default=DEFAULT_SETTLE_S, metavar="S",
        help="open the shared residual window S s after the longest shaper ends "
        f"(default {DEFAULT_SETTLE_S:g})",
    )  # fmt: skip
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.set_defaults(handler=run)


def _progress(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _check_write_options(args: argparse.Namespace) -> Path | None:
    """The file ``--write`` names (None without it); ConfigError for a bad combination."""
    if args.modes is not None and args.write is None:
        raise ConfigError("--modes says what --write designs: give --write FILE too")
    if args.write is None:
        return None
    if args.modes is None:
        raise ConfigError("--write needs --modes closed-loop (or --modes structural)")
    path = Path(args.write)
    if path.suffix not in {".yaml", ".yml"}:
        raise ConfigError(f"--write {args.write!r}: expected a .yaml file (a ROS 2 params file)")
    if not path.parent.is_dir():
        raise ConfigError(f"--write {args.write!r}: the folder {str(path.parent)!r} does not exist")
    return path


@dataclass(frozen=True)
class Study:
    """Everything the command found: modes, designs, their runs and metrics."""

    label: str
    run: RunConfig
    modes: list[ClosedLoopMode]
    continuous: list[ClosedLoopMode]
    plant_modes: list[ClosedLoopMode]
    notes: list[str]
    designs: dict[str, dict[str, ParamValue]]
    signals: dict[str, RunSignals]
    metrics: dict[str, Metrics]
    x1_deviation: dict[str, float]  # max |x1 - target| in the shared residual window (m)


def _designs(
    run: RunConfig, modes: list[ClosedLoopMode], shaper_type: str, notes: list[str]
) -> dict[str, dict[str, ParamValue]]:
    """The shapers compared, by name: their shaper node values."""
    from shaped_control.core.modes import shaper_design

    own = run.values["shaper"]
    none: dict[str, ParamValue] = {"extra_modes_wn_rad_s": (), "extra_modes_zeta": ()}
    designs = {
        UNSHAPED: {**none, "type": "none"},
        shaper_type: {
            **none,
            "type": shaper_type,
            "wn_rad_s": own["wn_rad_s"],
            "zeta": own["zeta"],
        },
    }
    try:
        structural = shaper_design(modes, shaper_type, with_loop=False)
    except ConfigError as error:
        notes.append(f"{error}: only the scenario's own mode is compared")
        return designs
    designs[f"{shaper_type}_closed_loop"] = structural
    multi = shaper_design(modes, shaper_type)
    if multi == structural:
        notes.append(
            "The loop has no complex pole pair of its own: the multi-mode design is the "
            f"structural mode alone ({shaper_type}_closed_loop)."
        )
    else:
        designs[MULTI] = multi
    return designs


def study(args: argparse.Namespace) -> Study:
    """Compute the modes, simulate the designs side by side and measure them."""
    from shaped_control.core.metrics import compare_metrics
    from shaped_control.core.modes import (
        closed_loop_modes,
        linearisation_notes,
        open_loop_modes,
    )
    from shaped_control.core.simulation import simulate_batch

    files = [scenario_path(args.params_file)] if args.params_file else []
    overrides = [cli_override(text) for text in args.param]
    run = resolve_run(files, overrides)
    scenario = run.scenario
    modes = closed_loop_modes(scenario)
    notes = linearisation_notes(scenario)
    designs = _designs(run, modes, args.type, notes)
    scenarios = [resolve_run(files, overrides, {"shaper": d}).scenario for d in designs.values()]
    _progress(f"simulating {len(designs)} shapers side by side: {', '.join(designs)} ...")
    results = simulate_batch(scenarios)
    signals = {name: r.signals() for name, r in zip(designs, results, strict=True)}
    metrics = compare_metrics(signals, settle_s=args.settle_s)
    target = scenario.trajectory.target_m
    x1_deviation = {}
    for name, s in signals.items():
        start, end = metrics[name].residual.window_s
        inside = (s.t_s >= start - 1e-12) & (s.t_s <= end)
        x1_deviation[name] = float(np.max(np.abs(s.x1[inside] - target)))
    label = Path(args.params_file).stem if args.params_file else "defaults"
    return Study(
        label=label,
        run=run,
        modes=modes,
        continuous=closed_loop_modes(scenario, discrete=False),
        plant_modes=open_loop_modes(scenario.plant),
        notes=notes,
        designs=designs,
        signals=signals,
        metrics=metrics,
        x1_deviation=x1_deviation,
    )


# -- tables and sentences -----------------------------------------------------------------


def _z_text(mode: ClosedLoopMode) -> str:
    if mode.z is None:
        return "-"
    if mode.kind == REAL:
        return f"{mode.z.real:.5f}" + (" (alternates)" if mode.alternates else "")
    return f"{abs(mode.z):.6f} at {np.degrees(np.angle(mode.z)):.3f} deg"


def modes_table(modes: Sequence[ClosedLoopMode]) -> str:
    """One row per mode: kind, wn, zeta, time constant, shape on x1 and x2, deflection, z."""
    header = (
        f"{'kind':<11}{'wn [rad/s]':>12}{'zeta':>9}{'tau [s]':>10}{'|x1|':>8}{'|x2|':>8}"
        f"{'|x2-x1|':>9}  z"
    )
    lines = [header, "-" * (len(header) + 24)]
    for m in modes:
        lines.append(
            f"{m.kind:<11}{m.wn_rad_s:>12.4f}{m.zeta:>9.4f}{m.time_constant_s:>10.4f}"
            f"{abs(m.shape[0]):>8.3f}{abs(m.shape[1]):>8.3f}{m.deflection:>9.3f}  {_z_text(m)}"
        )
    return "\n".join(lines)


#: Rows of the comparison: (label with unit, getter of (study, design name)).
_ROWS = (
    ("m1 rms error vs raw ref [mm]", lambda s, n: 1e3 * s.metrics[n].m1.rms_error),
    ("m1 rms error vs shaped ref [mm]", lambda s, n: 1e3 * s.metrics[n].m1.rms_error_shaped),
    ("m2 rms error vs raw ref [mm]", lambda s, n: 1e3 * s.metrics[n].m2.rms_error),
    ("m2 rms error vs shaped ref [mm]", lambda s, n: 1e3 * s.metrics[n].m2.rms_error_shaped),
    ("m2 deflection |x2-x1| [mm]", lambda s, n: 1e3 * s.metrics[n].residual.residual_vibration),
    ("m2 tool |x2-target| [mm]", lambda s, n: 1e3 * s.metrics[n].residual.residual_deviation),
    ("m1 |x1-target| [mm]", lambda s, n: 1e3 * s.x1_deviation[n]),
    ("peak |u| [N]", lambda s, n: s.metrics[n].effort.peak),
    ("shaper delay [s]", lambda s, n: s.metrics[n].shaper_delay_s),
)


def comparison_rows(result: Study) -> list[tuple[str, list[float]]]:
    """(label, one value per design) for every row of the comparison."""
    return [(label, [get(result, name) for name in result.designs]) for label, get in _ROWS]


def comparison_table(result: Study) -> str:
    """The designs side by side; the residual rows are over the one shared window."""
    names = list(result.designs)
    width = max(len(label) for label, _ in _ROWS)
    cells = [max(10, len(name)) for name in names]
    header = " " * width + "  " + "  ".join(n.rjust(w) for n, w in zip(names, cells, strict=True))
    lines = [header, "-" * len(header)]
    for label, values in comparison_rows(result):
        row = "  ".join(f"{v:.3f}".rjust(w) for v, w in zip(values, cells, strict=True))
        lines.append(label.ljust(width) + "  " + row)
    start, end = next(iter(result.metrics.values())).residual.window_s
    lines.append(f"residual window (shared): {start:.3f} to {end:.3f} s")
    return "\n".join(lines)


def _change(after: float, before: float) -> str:
    """``99 % less``, ``5 % more`` or ``the same`` (within 0.5 %)."""
    if before <= 0.0:
        return "n/a"
    change = 100.0 * (after / before - 1.0)
    if abs(change) < 0.5:
        return "the same"
    return f"{abs(change):.0f} % {'more' if change > 0 else 'less'}"


def _same_design(first: Mapping[str, ParamValue], second: Mapping[str, ParamValue]) -> bool:
    """Whether two shaper designs are equal within 0.1 % in every mode."""
    keys = ("wn_rad_s", "zeta")
    if first["extra_modes_wn_rad_s"] or second["extra_modes_wn_rad_s"]:
        return False
    return all(abs(float(first[k]) - float(second[k])) <= 1e-3 * float(second[k]) for k in keys)


def _buys(result: Study, best: str, base: str) -> str:
    """One sentence: what design ``best`` buys over ``base`` on both masses, and its cost."""
    after, before = result.metrics[best], result.metrics[base]
    deflection = (after.residual.residual_vibration, before.residual.residual_vibration)
    tool = (after.residual.residual_deviation, before.residual.residual_deviation)
    x1 = (result.x1_deviation[best], result.x1_deviation[base])
    return (
        f"{best} against {base}: m2 deflection {1e3 * deflection[0]:.3f} mm against "
        f"{1e3 * deflection[1]:.3f} mm ({_change(*deflection)}); m2 tool to target "
        f"{1e3 * tool[0]:.3f} against {1e3 * tool[1]:.3f} mm ({_change(*tool)}); m1 to target "
        f"{1e3 * x1[0]:.3f} against {1e3 * x1[1]:.3f} mm; m1 rms error vs the shaped "
        f"reference {1e3 * after.m1.rms_error_shaped:.2f} against "
        f"{1e3 * before.m1.rms_error_shaped:.2f} mm. Its cost: the move takes "
        f"{after.shaper_delay_s - before.shaper_delay_s:.3f} s longer, and m1's rms error vs "
        f"the raw reference is {1e3 * after.m1.rms_error:.2f} against "
        f"{1e3 * before.m1.rms_error:.2f} mm."
    )


def findings(result: Study, shaper_type: str) -> list[str]:
    """What the multi-mode design buys over the single mode, and what no shaper removes."""
    lines = []
    single = f"{shaper_type}_closed_loop"
    best = MULTI if MULTI in result.designs else single
    if best not in result.designs:
        return lines
    for base in (shaper_type, single):
        if base == best:
            continue
        if _same_design(result.designs[best], result.designs[base]):
            lines.append(f"{best} is {base}'s design within 0.1 %: the same shaper.")
        else:
            lines.append(_buys(result, best, base))
    real = [mode for mode in result.modes if mode.kind == REAL]
    if real:
        poles = ", ".join(
            f"{mode.wn_rad_s:.4g} rad/s (time constant {mode.time_constant_s:.3g} s"
            + (", alternating each sample)" if mode.alternates else ")")
            for mode in real
        )
        lines.append(
            f"Not removed by any shaper: the real pole(s) {poles}. A shaper's impulses are "
            "positive, so at a real pole s = -a their sum of A_i exp(a t_i) is never 0: its "
            "transient stays."
        )
    left = result.metrics[best]
    vibration, deviation = left.residual.residual_vibration, left.residual.residual_deviation
    if real and deviation > 3.0 * vibration:
        lines.append(
            f"What stays after {best}: m2 up to {1e3 * deviation:.3f} mm from the target "
            f"with a deflection of only {1e3 * vibration:.3f} mm; both masses are off the "
            f"target together (m1 up to {1e3 * result.x1_deviation[best]:.3f} mm): the real "
            "poles' slow return."
        )
    if left.effort.saturated_ms > 0.0:
        lines.append(
            f"The effort of {best} is at the actuator limit for "
            f"{left.effort.saturated_ms:.0f} ms of the run: there the loop is not linear, "
            "and no design from its linear modes cancels exactly; part of the remaining "
            f"deflection ({1e3 * vibration:.3f} mm) comes from there (a larger umax_n shows "
            "the linear loop's)."
        )
    return lines


# -- the report ---------------------------------------------------------------------------


def _shaper_text(design: Mapping[str, ParamValue]) -> str:
    if design["type"] == "none":
        return "none"
    text = f"{design['type']} at wn = {design['wn_rad_s']:g} rad/s, zeta = {design['zeta']:g}"
    extras = zip(design["extra_modes_wn_rad_s"], design["extra_modes_zeta"], strict=True)
    return text + "".join(f" * {design['type']} at {w:g} rad/s, {z:g}" for w, z in extras)


def _complex_text(value: complex) -> str:
    """``0.648-0.278j``, or ``1.000`` when the imaginary part is below the last digit."""
    if abs(value.imag) < 5e-4:
        return f"{value.real:.3f}"
    return f"{value.real:.3f}{value.imag:+.3f}j"


def _markdown_modes(
    modes: Sequence[ClosedLoopMode], continuous: Sequence[ClosedLoopMode] | None = None
) -> str:
    """A Markdown table of ``modes``; with ``continuous``, its z and its twin in that model."""
    head = "| kind | wn [rad/s] | zeta | tau [s] | x1 | x2 | \\|x2-x1\\| |"
    rule = "|---" * 7 + "|"
    if continuous is not None:
        head, rule = head + " z | continuous: wn, zeta |", rule + "---|---|"
    rows = [head, rule]
    for index, m in enumerate(modes):
        row = (
            f"| {m.kind} | {m.wn_rad_s:.4f} | {m.zeta:.4f} | {m.time_constant_s:.4f} | "
            f"{_complex_text(m.shape[0])} | {_complex_text(m.shape[1])} | {m.deflection:.3f} |"
        )
        if continuous is not None:
            twin = continuous[index] if index < len(continuous) else None
            same = f"{twin.wn_rad_s:.4f}, {twin.zeta:.4f}" if twin is not None else "-"
            row += f" {_z_text(m)} | {same} |"
        rows.append(row)
    return "\n".join(rows)


def _markdown_comparison(result: Study) -> str:
    names = list(result.designs)
    rows = ["| | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for label, values in comparison_rows(result):
        cell = label.replace("|", "\\|")
        rows.append(f"| {cell} | " + " | ".join(f"{v:.3f}" for v in values) + " |")
    return "\n".join(rows)


def report_markdown(result: Study, shaper_type: str, figures: Sequence[str]) -> str:
    """The run folder's report.md."""
    scenario = result.run.scenario
    controller = "PID" if isinstance(scenario.controller, PIDGains) else "SMC"
    start, end = next(iter(result.metrics.values())).residual.window_s
    parts = [
        f"# Closed-loop modes and multi-mode shaping: {result.label}",
        "",
        f"shaped_control {__version__}, {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC. "
        f"Controller {controller}, control period {scenario.dt_s:g} s. The modes are the "
        "eigenvalues z of the exact discrete-time closed loop (plant zero-order hold, the "
        "controller's difference equations), mapped to s = ln(z)/dt; the last column gives the "
        "continuous-time loop's for comparison.",
        "",
        "## Closed-loop modes",
        "",
        _markdown_modes(result.modes, result.continuous),
        "",
        "Shapes: the eigenvector on x1 and x2, divided by the larger of the two.",
        "",
        *[f"- {note}" for note in result.notes],
        "",
        "## The plant alone (no feedback)",
        "",
        _markdown_modes(result.plant_modes),
        "",
        "## Designs compared",
        "",
        *[f"- `{name}`: {_shaper_text(d)}" for name, d in result.designs.items()],
        "",
        f"## What it buys (offline simulation; one residual window, {start:.3f} to {end:.3f} s)",
        "",
        _markdown_comparison(result),
        "",
        *[f"- {line}" for line in findings(result, shaper_type)],
        "",
        "## Figures",
        "",
        *[f"![{name}]({name})" for name in figures],
        "",
    ]
    return "\n".join(parts)


def _plot_poles(result: Study, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_s, ax_z) = plt.subplots(1, 2, figsize=(11, 4.8), constrained_layout=True)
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
    pad = max(0.08 * (high - low), 5e-4)
    tall = max(abs(z.imag) for z in values) + pad
    ax_z.set_xlim(low - pad, high + pad)
    ax_z.set_ylim(-tall, tall)
    ax_z.set_aspect("equal")
    ax_z.set_xlabel("Re z")
    ax_z.set_ylabel("Im z")
    ax_z.set_title(
        f"z-plane (unit circle): the loop's eigenvalues at dt = {result.run.scenario.dt_s:g} s"
    )
    for ax in (ax_s, ax_z):
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_responses(result: Study, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
        axes[row, 0].set_ylabel(label)
        for ax in axes[row]:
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


# -- the params file ----------------------------------------------------------------------


def _yaml_value(value: ParamValue) -> Any:
    return list(value) if isinstance(value, tuple) else value


def params_file_text(run: RunConfig, shaper: Mapping[str, ParamValue], comment: str) -> str:
    """The scenario of ``run`` with the shaper values ``shaper``, as a ROS 2 params file.

    Every value is written (a complete scenario), the shared ones once in ``/**``; an empty
    list is left out (rcl cannot type it; the default is empty).
    """
    plant = run.values["plant"]
    sections: dict[str, Any] = {
        WILDCARD: {"ros__parameters": {name: plant[name] for name in _SHARED}}
    }
    for node in NODES:
        values = {**run.values[node], **(shaper if node == "shaper" else {})}
        kept = {n: _yaml_value(v) for n, v in values.items() if n not in _SHARED and v != ()}
        sections[node] = {"ros__parameters": kept}
    if "recorder" in run.sections:
        sections["recorder"] = run.sections["recorder"]
    header = "".join(f"# {line}\n" for line in comment.splitlines())
    return header + yaml.dump(sections, Dumper=_ParamsDumper, sort_keys=False)


class _ParamsDumper(yaml.SafeDumper):
    """Block mappings, flow lists (``[6.6, 7.1]``), as the package's scenario files are."""

    def represent_list(self, data: list[Any]) -> yaml.Node:
        return self.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)


_ParamsDumper.add_representer(list, _ParamsDumper.represent_list)


def _write_params(path: Path, result: Study, which: str, shaper_type: str) -> dict[str, Any]:
    """Write the design ``which`` to ``path`` and read it back as a run would."""
    from shaped_control.core.modes import shaper_design

    design = shaper_design(result.modes, shaper_type, with_loop=DESIGNS[which])
    comment = (
        f"{result.label} with a {which} {shaper_type} design from `shaped-control modes` "
        f"(shaped_control {__version__}):\n{_shaper_text(design)}\n"
        "Run: ros2 run shaped_control graph --ros-args --params-file " + path.name
    )
    path.write_text(params_file_text(result.run, design, comment))
    written = resolve_run([path]).values["shaper"]
    if any(written[name] != value for name, value in design.items()):
        raise ConfigError(f"--write {str(path)!r}: the file does not read back as the design")
    return design


# -- the command --------------------------------------------------------------------------


def _json(result: Study, folder: Path, written: Path | None) -> dict[str, Any]:
    comparison = {}
    for name, metrics in result.metrics.items():
        comparison[name] = {**metrics.to_dict(), "m1_residual_deviation": result.x1_deviation[name]}
    return {
        "scenario": result.label,
        "model": "exact discrete-time closed loop, s = ln(z)/dt",
        "dt_s": result.run.scenario.dt_s,
        "closed_loop": [m.to_dict() for m in result.modes],
        "continuous": [m.to_dict() for m in result.continuous],
        "open_loop": [m.to_dict() for m in result.plant_modes],
        "notes": result.notes,
        "designs": {
            name: {key: _yaml_value(value) for key, value in design.items()}
            for name, design in result.designs.items()
        },
        "comparison": comparison,
        "run_folder": str(folder),
        "written": None if written is None else str(written),
    }


def run(args: argparse.Namespace) -> int:
    """Handler of ``shaped-control modes``."""
    from shaped_control.main_job import new_run_folder
    from shaped_control.report import json_text

    write = _check_write_options(args)
    require_non_negative("settle_s", args.settle_s, "the residual window")
    out = Path(args.out)
    blocked = next((p for p in (out, *out.parents) if p.exists() and not p.is_dir()), None)
    if blocked is not None:
        raise ConfigError(f"--out {str(out)!r}: {str(blocked)!r} is a file, not a folder")
    result = study(args)
    if write is not None:
        _write_params(write, result, args.modes, args.type)
    folder = new_run_folder(out, f"modes-{result.label}"[:60])
    _progress(f"writing the report into {folder} ...")
    figures = [
        _plot_poles(result, folder / "poles.png").name,
        _plot_responses(result, folder / "responses.png").name,
    ]
    (folder / "report.md").write_text(report_markdown(result, args.type, figures))
    as_json = _json(result, folder, write)
    (folder / "modes.json").write_text(json_text(as_json) + "\n")
    if args.json:
        print(json_text(as_json))
        return 0
    dt = result.run.scenario.dt_s
    print(f"closed-loop modes of {result.label} (exact discrete-time loop at {dt:g} s):")
    print(modes_table(result.modes))
    for note in result.notes:
        print(f"note: {note}")
    print()
    print(comparison_table(result))
    print()
    for line in findings(result, args.type):
        print(line)
    if write is not None:
        print(f"\nwrote {write} ({args.modes} design)")
    print(f"\nwritten: {folder}/ (report.md, poles.png, responses.png, modes.json)")
    return 0
