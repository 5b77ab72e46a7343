"""``shaped-control commission``: excite, identify, recommend, verify, compare.

1. Excite: run the commissioning scenario (short moves, quiet waits, unshaped) over the
   node graph in lockstep, recorded (or offline with ``--offline``).
2. Identify the modes from that run (``core.identify``) and take the structural one.
3. Recommend a shaper for its band (frequency and damping with their uncertainty,
   widened to at least ``--wn-fraction``) with ``core.recommend``.
4. Verify: run the paper's move (the trajectory's defaults) with the same plant and
   controller and the commissioned shaper.
5. Compare it with the unshaped run and with the same design for the nominal mode (the
   shaper table's defaults, the paper's 10 rad/s and 5 %), all in one residual window
   (``compare_metrics``).

The run folder holds the excitation's bag, the identification (JSON and figure), the
commissioned params file (``commissioned_shaper.yaml``: a ``shaper:`` section for
``--params-file``), the verification runs, ``report.md``, ``summary.json`` and
``comparison.png``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from shaped_control.config import cli_override, resolve_run, scenario_path
from shaped_control.core.errors import ConfigError, ShapedControlError, require_range
from shaped_control.core.identify import (
    DEFAULT_MAX_WN_RAD_S,
    Identification,
    IdentificationSignals,
    IdentifiedMode,
    identify,
)
from shaped_control.core.metrics import RunSignals
from shaped_control.core.parameters import PARAMETERS
from shaped_control.core.simulation import simulate
from shaped_control.report import json_text

#: The excitation run by default.
DEFAULT_SCENARIO = "commissioning"
#: Least half-width of the band the shaper must cover, as a fraction of wn: the
#: identification's own uncertainty is often far smaller than the machine's drift.
DEFAULT_WN_FRACTION = 0.05
#: Standard errors on each side of the identified values that the band spans.
BAND_SIGMAS = 3.0
#: The verification's move: the trajectory's defaults (the paper's ramp-wait-return).
VERIFY_TRAJECTORY = {p.name: p.default for p in PARAMETERS if p.node == "trajectory"}
#: The nominal mode: the shaper table's defaults (the paper's 10 rad/s, 5 %).
NOMINAL = {
    p.name: p.default for p in PARAMETERS if p.node == "shaper" and p.name in ("wn_rad_s", "zeta")
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``commission`` to ``parser``."""
    parser.add_argument(
        "--params-file", default=DEFAULT_SCENARIO, metavar="SCENARIO",
        help=f"the excitation: a scenario name or params file (default {DEFAULT_SCENARIO}; "
        "commissioning_smc for SMC)",
    )  # fmt: skip
    parser.add_argument(
        "-p", "--param", action="append", default=[], metavar="NODE.NAME=VALUE",
        help="override a parameter of every run, e.g. -p plant.k2_n_m=5 (a mistuned machine)",
    )  # fmt: skip
    parser.add_argument(
        "--tolerance", type=float, default=0.05,
        help="vibration the recommended shaper may leave anywhere in the band (default 0.05)",
    )  # fmt: skip
    parser.add_argument(
        "--wn-fraction", type=float, default=DEFAULT_WN_FRACTION, metavar="F",
        help=f"least half-width of the band, a fraction of wn (default {DEFAULT_WN_FRACTION:g})",
    )  # fmt: skip
    parser.add_argument(
        "--max-wn", type=float, default=DEFAULT_MAX_WN_RAD_S, metavar="RAD_S",
        help=f"top of the band searched [rad/s] (default {DEFAULT_MAX_WN_RAD_S:g})",
    )  # fmt: skip
    parser.add_argument(
        "--offline", action="store_true", help="use the offline simulator instead of the graph"
    )
    parser.add_argument("--out", default="runs", help="parent of the run folder (default runs)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


class _Runner:
    """Runs one configuration over the graph (recorded into the run folder) or offline."""

    def __init__(self, files: Sequence[Path], overrides: Sequence[str], offline: bool) -> None:
        self.files = list(files)
        self.overrides = [cli_override(text) for text in overrides]
        self.offline = offline
        self.folder: Path | None = None

    def config(self, values: Mapping[str, Mapping[str, Any]] | None = None) -> Any:
        """The run's resolved configuration (files, then -p, then ``values``)."""
        return resolve_run(self.files, self.overrides, values)

    def bag(self, name: str, values: Mapping[str, Mapping[str, Any]] | None) -> Path:
        """Run over the lockstep graph, recorded; the bag's path."""
        from shaped_control.nodes.graph import Graph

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
        from shaped_control.bag.identification import load_identification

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
        from shaped_control.bag.analysis import load_run

        return load_run(self.bag(name, values)).signals


def band_of(mode: IdentifiedMode, wn_fraction: float) -> Any:
    """The band a shaper must cover for ``mode``: BAND_SIGMAS standard errors each way."""
    from shaped_control.core.recommend import Band

    half = max(BAND_SIGMAS * mode.wn_std, wn_fraction * mode.wn_rad_s)
    zeta_half = BAND_SIGMAS * mode.zeta_std
    return Band(
        mode.wn_rad_s - half,
        mode.wn_rad_s + half,
        max(0.0, mode.zeta - zeta_half),
        min(0.99, mode.zeta + zeta_half),
    )


def params_file_text(params: Mapping[str, Any], mode: IdentifiedMode, source: str) -> str:
    """The commissioned shaper as a params file (a ``shaper:`` section)."""
    lines = [
        "# Commissioned by shaped-control commission: the shaper for the identified mode",
        f"# {mode.wn_rad_s:.4f} +- {mode.wn_std:.4f} rad/s, zeta {mode.zeta:.4f} +- "
        f"{mode.zeta_std:.4f} (from {source}).",
        "# Use: --params-file <scenario> --params-file commissioned_shaper.yaml",
        "shaper:",
        "  ros__parameters:",
    ]
    for name, value in params.items():
        text = f"{value!r}" if isinstance(value, float) else str(value)
        lines.append(f"    {name}: {text}")
    return "\n".join(lines) + "\n"


def _strongest(result: Identification) -> IdentifiedMode:
    structural = result.structural
    if not structural:
        raise ConfigError(
            "nothing to commission: " + "; ".join(result.statements()) + " (no shaper needed)"
        )
    return max(structural, key=lambda m: max(d.detectability for d in m.detections.values()))


def run(args: argparse.Namespace) -> int:
    """Handler of ``shaped-control commission``."""
    from shaped_control.main_job import new_run_folder

    require_range("--tolerance", args.tolerance, 0.0, 1.0, low_open=True, high_open=True)
    require_range("--wn-fraction", args.wn_fraction, 0.0, 0.5, high_open=True)
    runner = _Runner([scenario_path(args.params_file)], args.param, args.offline)
    config = runner.config()  # refuse a bad scenario or -p before anything runs
    dt = config.scenario.dt_s
    if not args.offline:
        from shaped_control.main_job import _check_graph_files

        _check_graph_files(runner.files)
    runner.folder = folder = new_run_folder(Path(args.out), "commission")
    try:
        return _chain(args, runner, folder, dt)
    except (ShapedControlError, KeyboardInterrupt) as error:
        why = "interrupted" if isinstance(error, KeyboardInterrupt) else str(error)
        (folder / "INCOMPLETE.txt").write_text(f"The commissioning stopped: {why}\n")
        print(f"{folder} keeps what was done; see INCOMPLETE.txt", file=sys.stderr)
        raise


def _chain(args: argparse.Namespace, runner: _Runner, folder: Path, dt: float) -> int:
    """Steps 1 to 5 into ``folder``; the summary printed."""
    from shaped_control.core.metrics import compare_metrics, reduction
    from shaped_control.identify_cli import modes_table, plot_identification
    from shaped_control.report import plot_comparison

    say = lambda text: print(text, file=sys.stderr, flush=True)  # noqa: E731
    started = time.monotonic()
    say(f"run folder: {folder}\n[1/5] exciting ({args.params_file}) ...")
    signals, source = runner.excite()
    say("[2/5] identifying ...")
    result = identify(signals, max_wn_rad_s=args.max_wn)
    (folder / "identification.json").write_text(json_text(result.to_dict()) + "\n")
    plot_identification(result, "excitation: identified modes", folder / "identify.png")
    mode = _strongest(result)
    say(f"      {mode.kind} mode {mode.wn_rad_s:.4f} rad/s, zeta {mode.zeta:.4f}")
    say("[3/5] recommending a shaper ...")
    from shaped_control.core.recommend import recommend_shaper

    band = band_of(mode, args.wn_fraction)
    recommendation = recommend_shaper(band, args.tolerance, dt)
    (folder / "commissioned_shaper.yaml").write_text(
        params_file_text(recommendation.params, mode, source)
    )
    nominal = {**recommendation.params, **NOMINAL}  # the same design, for the nominal mode
    say(f"      {recommendation.params}")
    runs: dict[str, RunSignals] = {}
    for step, name, shaper in (
        (4, "commissioned", recommendation.params),
        (5, "unshaped", {"type": "none"}),
        (5, "nominal", nominal),
    ):
        say(f"[{step}/5] {'verifying' if step == 4 else 'comparing'}: {name} run ...")
        runs[name] = runner.verify(name, shaper)
    metrics = compare_metrics(runs)
    base = metrics["unshaped"].residual.residual_vibration
    rows = {
        name: {
            "residual_vibration_m": m.residual.residual_vibration,
            "removed_fraction": reduction(base, m.residual.residual_vibration),
            "peak_effort_n": m.effort.peak,
            "window_s": list(m.residual.window_s),
        }
        for name, m in metrics.items()
    }
    plot_comparison(runs, folder / "comparison.png")
    summary = {
        "identified": mode.to_dict(),
        "band": {
            "wn_rad_s": [band.wn_low_rad_s, band.wn_high_rad_s],
            "zeta": [band.zeta_low, band.zeta_high],
        },
        "recommended": {
            "params": dict(recommendation.params),
            "worst_vibration": recommendation.worst_vibration,
        },
        "nominal": nominal,
        "verification": rows,
        "excitation": source,
        "wall_s": time.monotonic() - started,
    }
    (folder / "summary.json").write_text(json_text(summary) + "\n")
    report = _report(
        args,
        result=result,
        mode=mode,
        band=band,
        recommendation=recommendation,
        nominal=nominal,
        rows=rows,
        source=source,
    )
    (folder / "report.md").write_text(report)
    if args.json:
        print(json_text(summary))
    else:
        print(modes_table({"excitation": result}))
        print()
        print(_verification_table(rows))
        print(f"\nwritten: {folder}/ (report.md, commissioned_shaper.yaml, figures)")
    return 0


def _verification_table(rows: Mapping[str, Mapping[str, Any]]) -> str:
    """The verification, one line per run."""
    lines = [
        f"{'run':<14} {'residual |x2-x1| [mm]':>22} {'removed':>9} {'peak |u| [N]':>13}",
        "-" * 61,
    ]
    for name, row in rows.items():
        removed = row["removed_fraction"]
        share = "-" if removed is None else f"{100 * removed:.1f} %"
        lines.append(
            f"{name:<14} {1e3 * row['residual_vibration_m']:>22.3f} {share:>9} "
            f"{row['peak_effort_n']:>13.2f}"
        )
    return "\n".join(lines)


def _report(
    args: argparse.Namespace,
    *,
    result: Identification,
    mode: IdentifiedMode,
    band: Any,
    recommendation: Any,
    nominal: Mapping[str, Any],
    rows: Mapping[str, Mapping[str, Any]],
    source: str,
) -> str:
    """The Markdown report of the whole chain."""
    from shaped_control.identify_cli import modes_table

    window = rows["unshaped"]["window_s"]
    lines = [
        "# Commissioning report",
        "",
        f"Excitation: `{args.params_file}` {' '.join(args.param)} ({source}).",
        "",
        "## Identified modes",
        "",
        "```",
        modes_table({"excitation": result}),
        "```",
        "",
        *[f"- {line}" for line in result.statements()],
        "",
        "![identification](identify.png)",
        "",
        "## Recommended shaper",
        "",
        f"For the {mode.kind} mode {mode.wn_rad_s:.4f} rad/s, zeta {mode.zeta:.4f}: band "
        f"{band.wn_low_rad_s:.3f} to {band.wn_high_rad_s:.3f} rad/s, zeta {band.zeta_low:.4f} "
        f"to {band.zeta_high:.4f}, tolerance {args.tolerance:g}.",
        "",
        f"`{dict(recommendation.params)}` (worst vibration in the band "
        f"{100 * recommendation.worst_vibration:.2f} %); written to `commissioned_shaper.yaml`.",
        "",
        "## Verification (the paper's move, same machine)",
        "",
        f"Residual window shared by the three runs: {window[0]:.3f} to {window[1]:.3f} s. "
        f"Nominal: `{dict(nominal)}`.",
        "",
        "```",
        _verification_table(rows),
        "```",
        "",
        "![comparison](comparison.png)",
        "",
    ]
    return "\n".join(lines)
