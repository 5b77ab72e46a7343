"""The work of `commission`: excite, identify, recommend, verify, into a run folder."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shaped_control.bag.analysis import load_run
from shaped_control.bag.identification import load_identification
from shaped_control.commands._shared.output import json_text, progress
from shaped_control.commands._shared.run_figures import plot_comparison
from shaped_control.commands.commission.design import (
    MultiModeDesign,
    band_dict,
    band_of,
    commissioned_params_text,
    multimode_design,
)
from shaped_control.commands.identify.figures import plot_identification
from shaped_control.config import cli_override, resolve_run
from shaped_control.core.errors import ConfigError, ShapedControlError
from shaped_control.core.identify import (
    Identification,
    IdentificationSignals,
    IdentifiedMode,
    identify,
)
from shaped_control.core.metrics import RunSignals, compare_metrics, reduction
from shaped_control.core.parameters import PARAMETERS, parameter
from shaped_control.core.recommend import recommend_shaper
from shaped_control.core.shapers import Shaper
from shaped_control.core.simulation import simulate

#: The excitation run by default.
DEFAULT_SCENARIO = "commissioning"


#: Least half-width of the band the shaper must cover, as a fraction of wn: the
#: identification's own uncertainty is often far smaller than the machine's drift.
DEFAULT_WN_FRACTION = 0.05


#: The verification's move: the trajectory's defaults (the paper's ramp-wait-return).
VERIFY_TRAJECTORY = {p.name: p.default for p in PARAMETERS if p.node == "trajectory"}


#: The nominal mode: the shaper table's defaults (the paper's 10 rad/s, 5 %).
NOMINAL = {name: parameter("shaper", name).default for name in ("wn_rad_s", "zeta")}


#: The verification runs, in the order the tables show them.
RUN_ORDER = ("unshaped", "nominal", "structural_only", "commissioned")


class Runner:
    """Runs one configuration over the graph (recorded into the run folder) or offline."""

    def __init__(self, files: Sequence[Path], overrides: Sequence[str], offline: bool) -> None:
        self.files = list(files)
        self.overrides = [cli_override(text) for text in overrides]
        self.offline = offline
        self.folder: Path | None = None

    def config(self, values: Mapping[str, Mapping[str, Any]] | None = None) -> Any:
        """The run's resolved configuration (files, then -p, then ``values``)."""
        return resolve_run(self.files, self.overrides, values)

    def shaper_of(self, params: Mapping[str, Any]) -> Shaper:
        """The shaper node's shaper for ``params`` on this machine (ConfigError if refused)."""
        return self.config({"shaper": dict(params)}).scenario.shaper

    def bag(self, name: str, values: Mapping[str, Mapping[str, Any]] | None) -> Path:
        """Run over the lockstep graph, recorded; the bag's path."""
        from shaped_control.nodes.graph import Graph  # noqa: PLC0415 (rclpy: graph runs only)

        assert self.folder is not None
        merged = self._merged(values)
        recorder = {"output_dir": str(self.folder), "run_name": f"{name}_bag"}
        quiet = ["--ros-args", "--log-level", "warn"]
        with Graph(None, values=merged, args=quiet, recorder=recorder) as graph:
            result = graph.run()
        if not result.finished:
            raise ShapedControlError(f"the graph stopped before the end of the {name} run")
        return self.folder / f"{name}_bag"

    def _merged(self, values: Mapping[str, Mapping[str, Any]] | None) -> dict[str, Any]:
        """Every node's resolved values with ``values`` on top: what the graph is given."""
        return {node: dict(v) for node, v in self.config(values).values.items()}

    def excite(self) -> tuple[IdentificationSignals, str]:
        """Step 1: the excitation run's identification signals, and where they came from."""
        if self.offline:
            config = self.config()
            return IdentificationSignals.of_simulation(
                simulate(config.scenario), config.scenario
            ), "offline simulation"
        bag = self.bag("excitation", None)
        return load_identification(bag)[0], str(bag)

    def verify(self, name: str, shaper: Mapping[str, Any]) -> RunSignals:
        """Steps 4-5: the paper's move on the same machine with ``shaper``."""
        values = {
            "trajectory": VERIFY_TRAJECTORY,
            "shaper": dict(shaper),
            "plant": {"duration_s": 0.0, "imu_enabled": False},
        }
        if self.offline:
            return simulate(self.config(values).scenario).signals()
        return load_run(self.bag(name, values)).signals


def _strongest(result: Identification) -> IdentifiedMode:
    structural = result.structural
    if not structural:
        raise ConfigError(
            "nothing to commission: " + "; ".join(result.statements()) + " (no shaper needed)"
        )
    return max(structural, key=lambda m: max(d.detectability for d in m.detections.values()))


@dataclass(frozen=True)
class Commissioned:
    """What the chain found: the summary (summary.json) and what the report needs besides."""

    summary: dict[str, Any]
    result: Identification
    recommended_type: str
    multimode: MultiModeDesign | None


@dataclass(frozen=True)
class Request:
    """What a commissioning asks: the excitation's name and the design's limits."""

    excitation: str
    max_wn_rad_s: float
    wn_fraction: float
    tolerance: float


def commission(request: Request, runner: Runner, folder: Path) -> Commissioned:
    """Steps 1 to 5 into ``folder``: each step's files written as soon as it is done."""
    started = time.monotonic()
    progress(f"run folder: {folder}\n[1/5] exciting ({request.excitation}) ...")
    signals, source = runner.excite()
    progress("[2/5] identifying ...")
    result = identify(signals, max_wn_rad_s=request.max_wn_rad_s)
    (folder / "identification.json").write_text(json_text(result.to_dict()) + "\n")
    plot_identification(result, "excitation: identified modes", folder / "identify.png")
    mode = _strongest(result)
    loops = [m for m in result.modes if m.kind == "loop"]
    for found in (mode, *loops):
        progress(f"      {found.kind} mode {found.wn_rad_s:.4f} rad/s, zeta {found.zeta:.4f}")
    progress("[3/5] recommending a shaper ...")
    band = band_of(mode, request.wn_fraction)
    recommendation = recommend_shaper(band, request.tolerance, runner.config().scenario.dt_s)
    multimode = None
    if loops:
        multimode = multimode_design(
            recommendation, mode, loops, request.wn_fraction, runner.shaper_of
        )
    commissioned = dict(recommendation.params if multimode is None else multimode.params)
    (folder / "commissioned_shaper.yaml").write_text(
        commissioned_params_text(commissioned, mode, loops, source)
    )
    nominal = {**recommendation.params, **NOMINAL}  # the same design, for the nominal mode
    progress(f"      {commissioned}")
    shapers = {"commissioned": commissioned, "unshaped": {"type": "none"}, "nominal": nominal}
    if multimode is not None:
        shapers["structural_only"] = dict(recommendation.params)
    rows, without = _verify(runner, shapers, folder)
    summary = {
        "identified": mode.to_dict(),
        "loop_modes": [loop.to_dict() for loop in loops],
        "band": band_dict(band),
        "recommended": {
            "params": dict(recommendation.params),
            "worst_vibration": recommendation.worst_vibration,
            "duration_s": recommendation.duration_s,
        },
        "multimode": None if multimode is None else multimode.to_dict(),
        "commissioned": commissioned,
        "nominal": nominal,
        "verification": rows,
        "without_multimode": without,
        "excitation": source,
        "wall_s": time.monotonic() - started,
    }
    return Commissioned(summary, result, recommendation.type, multimode)


def _verify(
    runner: Runner, shapers: Mapping[str, Mapping[str, Any]], folder: Path
) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]] | None]:
    """Steps 4-5: every shaper on the paper's move; the rows, with and without multi-mode."""
    verified: dict[str, RunSignals] = {}
    for index, (name, shaper) in enumerate(shapers.items()):
        progress(f"{'[4/5] verifying' if index == 0 else '[5/5] comparing'}: {name} run ...")
        verified[name] = runner.verify(name, shaper)
    runs = {name: verified[name] for name in RUN_ORDER if name in verified}
    rows = verification_rows(runs, shapers)
    without = None
    if "structural_only" in shapers:  # the window the others would share without the longest
        without = verification_rows({k: v for k, v in runs.items() if k != "commissioned"}, shapers)
    plot_comparison(runs, folder / "comparison.png", title="commission, verification runs")
    return rows, without


def verification_rows(
    runs: Mapping[str, RunSignals], shapers: Mapping[str, Mapping[str, Any]]
) -> dict[str, dict[str, Any]]:
    """Each run's residual in the window ``runs`` share, and what it removes of the unshaped."""
    metrics = compare_metrics(runs)
    base = metrics["unshaped"].residual.residual_vibration
    return {
        name: {
            "shaper": dict(shapers[name]),
            "shaper_delay_s": m.shaper_delay_s,
            "residual_vibration_m": m.residual.residual_vibration,
            "removed_fraction": reduction(base, m.residual.residual_vibration),
            "residual_deviation_m": m.residual.residual_deviation,
            "peak_effort_n": m.effort.peak,
            "window_s": list(m.residual.window_s),
        }
        for name, m in metrics.items()
    }
