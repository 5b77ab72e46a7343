"""The report of `modes`: tables, findings, Markdown, JSON and the params file of a design."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from shaped_control import __version__
from shaped_control.commands._shared.tables import markdown_table
from shaped_control.commands.modes.compute import DESIGNS, MULTI, Study
from shaped_control.config import ROS_PARAMETERS, RunConfig, params_file_text, resolve_run
from shaped_control.core.controllers import PIDGains
from shaped_control.core.errors import ConfigError
from shaped_control.core.modes import REAL, ClosedLoopMode, shaper_design
from shaped_control.core.parameters import NODES, PARAMETERS, WILDCARD, ParamValue

#: The shared parameters, written once in ``/**``, in the table's order.
SHARED = tuple(spec.name for spec in PARAMETERS if spec.shared)


def _z_text(mode: ClosedLoopMode) -> str:
    if mode.z is None:
        return "-"
    if mode.kind == REAL:
        return f"{mode.z.real:.5f}" + (" (alternates)" if mode.alternates else "")
    return f"{abs(mode.z):.6f} at {np.degrees(np.angle(mode.z)):.3f} deg"


def closed_loop_modes_table(modes: Sequence[ClosedLoopMode]) -> str:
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
    header = ["kind", "wn [rad/s]", "zeta", "tau [s]", "x1", "x2", "\\|x2-x1\\|"]
    if continuous is not None:
        header += ["z", "continuous: wn, zeta"]
    rows = []
    for index, m in enumerate(modes):
        row = [m.kind, f"{m.wn_rad_s:.4f}", f"{m.zeta:.4f}", f"{m.time_constant_s:.4f}",
               _complex_text(m.shape[0]), _complex_text(m.shape[1]),
               f"{m.deflection:.3f}"]  # fmt: skip
        if continuous is not None:
            twin = continuous[index] if index < len(continuous) else None
            row += [
                _z_text(m),
                f"{twin.wn_rad_s:.4f}, {twin.zeta:.4f}" if twin is not None else "-",
            ]
        rows.append(row)
    rows = markdown_table(header, rows)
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


def _listed(value: ParamValue) -> Any:
    return list(value) if isinstance(value, tuple) else value


def design_params_text(run: RunConfig, shaper: Mapping[str, ParamValue], comment: str) -> str:
    """The scenario of ``run`` with the shaper values ``shaper``, as a ROS 2 params file.

    Every value is written (a complete scenario), the shared ones once in ``/**``; an empty
    list is left out (rcl cannot type it; the default is empty).
    """
    plant = run.values["plant"]
    sections: dict[str, Any] = {WILDCARD: {ROS_PARAMETERS: {name: plant[name] for name in SHARED}}}
    for node in NODES:
        values = {**run.values[node], **(shaper if node == "shaper" else {})}
        kept = {n: v for n, v in values.items() if n not in SHARED and v != ()}
        sections[node] = {ROS_PARAMETERS: kept}
    if "recorder" in run.sections:
        sections["recorder"] = run.sections["recorder"]
    return params_file_text(sections, comment)


def write_design_params(path: Path, result: Study, which: str, shaper_type: str) -> dict[str, Any]:
    """Write the design ``which`` to ``path`` and read it back as a run would."""
    design = shaper_design(result.modes, shaper_type, with_loop=DESIGNS[which])
    comment = (
        f"{result.label} with a {which} {shaper_type} design from `shaped-control modes` "
        f"(shaped_control {__version__}):\n{_shaper_text(design)}\n"
        "Run: ros2 run shaped_control graph --ros-args --params-file " + path.name
    )
    path.write_text(design_params_text(result.run, design, comment))
    written = resolve_run([path]).values["shaper"]
    if any(written[name] != value for name, value in design.items()):
        raise ConfigError(f"--write {str(path)!r}: the file does not read back as the design")
    return design


def modes_json(result: Study, folder: Path, written: Path | None) -> dict[str, Any]:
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
            name: {key: _listed(value) for key, value in design.items()}
            for name, design in result.designs.items()
        },
        "comparison": comparison,
        "run_folder": str(folder),
        "written": None if written is None else str(written),
    }
