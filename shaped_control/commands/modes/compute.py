"""The work of `modes`: the closed loop's modes, the designs for them, their runs measured."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shaped_control.commands._shared.output import progress
from shaped_control.config import RunConfig, cli_override, resolve_run, scenario_path
from shaped_control.core.errors import ConfigError
from shaped_control.core.metrics import Metrics, RunSignals, compare_metrics
from shaped_control.core.modes import (
    ClosedLoopMode,
    closed_loop_modes,
    linearisation_notes,
    open_loop_modes,
    shaper_design,
)
from shaped_control.core.parameters import ParamValue
from shaped_control.core.simulation import simulate_batch

#: The names of the unshaped run and of the multi-mode design.
UNSHAPED, MULTI = "unshaped", "multi_mode"
#: What ``--write`` designs: the structural mode and the loop's pairs, or the former alone.
DESIGNS = {"closed-loop": True, "structural": False}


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


def study(
    params_file: str | None, overrides: Sequence[str], shaper_type: str, settle_s: float
) -> Study:
    """Compute the modes, simulate the designs side by side and measure them."""
    files = [scenario_path(params_file)] if params_file else []
    given = [cli_override(text) for text in overrides]
    run = resolve_run(files, given)
    scenario = run.scenario
    modes = closed_loop_modes(scenario)
    notes = linearisation_notes(scenario)
    designs = _designs(run, modes, shaper_type, notes)
    scenarios = [resolve_run(files, given, {"shaper": d}).scenario for d in designs.values()]
    progress(f"simulating {len(designs)} shapers side by side: {', '.join(designs)} ...")
    results = simulate_batch(scenarios)
    signals = {name: r.signals() for name, r in zip(designs, results, strict=True)}
    metrics = compare_metrics(signals, settle_s=settle_s)
    target = scenario.trajectory.target_m
    x1_deviation = {}
    for name, s in signals.items():
        start, end = metrics[name].residual.window_s
        inside = (s.t_s >= start - 1e-12) & (s.t_s <= end)
        x1_deviation[name] = float(np.max(np.abs(s.x1[inside] - target)))
    label = Path(params_file).stem if params_file else "defaults"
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
