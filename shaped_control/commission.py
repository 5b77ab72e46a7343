"""``shaped-control commission``: excite, identify, recommend, verify, compare.

1. Excite: run the commissioning scenario (short moves, quiet waits, unshaped) over the
   node graph in lockstep, recorded (or offline with ``--offline``).
2. Identify the modes from that run (``core.identify``): the structural one, and the
   loop's own lightly damped pairs.
3. Recommend a shaper for the structural mode's band (frequency and damping with their
   uncertainty, widened to at least ``--wn-fraction``) with ``core.recommend``. With loop
   modes identified, convolve it with a design for each of them (``extra_modes_*``: the
   shaper node shapes every extra mode with the primary's type, so of the types that meet
   the structural band the one whose whole multi-mode shaper is shortest is taken).
4. Verify: run the paper's move (the trajectory's defaults) with the same plant and
   controller and the commissioned shaper.
5. Compare it with the unshaped run, with the same design for the nominal mode (the
   shaper table's defaults, the paper's 10 rad/s and 5 %) and, when it is multi-mode,
   with the structural design alone, all in one residual window (``compare_metrics``).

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

from shaped_control.commission_design import (
    MultiModeDesign,
    band_dict,
    band_of,
    multimode_design,
    params_file_text,
)
from shaped_control.config import cli_override, resolve_run, scenario_path
from shaped_control.core.errors import ConfigError, ShapedControlError, require_range
from shaped_control.core.identify import (
    Identification,
    IdentificationSignals,
    IdentifiedMode,
    identify,
)
from shaped_control.core.metrics import RunSignals
from shaped_control.core.parameters import PARAMETERS
from shaped_control.core.recommend import recommend_shaper
from shaped_control.core.shapers import Shaper
from shaped_control.core.simulation import simulate
from shaped_control.identify_cli import add_max_wn_argument
from shaped_control.report import json_text

#: The excitation run by default.
DEFAULT_SCENARIO = "commissioning"
#: Least half-width of the band the shaper must cover, as a fraction of wn: the
#: identification's own uncertainty is often far smaller than the machine's drift.
DEFAULT_WN_FRACTION = 0.05
#: The verification's move: the trajectory's defaults (the paper's ramp-wait-return).
VERIFY_TRAJECTORY = {p.name: p.default for p in PARAMETERS if p.node == "trajectory"}
#: The nominal mode: the shaper table's defaults (the paper's 10 rad/s, 5 %).
NOMINAL = {
    p.name: p.default for p in PARAMETERS if p.node == "shaper" and p.name in ("wn_rad_s", "zeta")
}

#: The verification runs, in the order the tables show them.
RUN_ORDER = ("unshaped", "nominal", "structural_only", "commissioned")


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
    add_max_wn_argument(parser)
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

    def shaper_of(self, params: Mapping[str, Any]) -> Shaper:
        """The shaper node's shaper for ``params`` on this machine (ConfigError if refused)."""
        return self.config({"shaper": dict(params)}).scenario.shaper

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


def _strongest(result: Identification) -> IdentifiedMode:
    structural = result.structural
    if not structural:
        raise ConfigError(
            "nothing to commission: " + "; ".join(result.statements()) + " (no shaper needed)"
        )
    return max(structural, key=lambda m: max(d.detectability for d in m.detections.values()))


def run(args: argparse.Namespace) -> int:
    """Handler of ``shaped-control commission``."""
    from shaped_control.main_job import check_graph_files, check_out, new_run_folder

    require_range("--tolerance", args.tolerance, 0.0, 1.0, low_open=True, high_open=True)
    require_range("--wn-fraction", args.wn_fraction, 0.0, 0.5, high_open=True)
    runner = _Runner([scenario_path(args.params_file)], args.param, args.offline)
    config = runner.config()  # refuse a bad scenario or -p before anything runs
    dt = config.scenario.dt_s
    check_out(Path(args.out))
    if not args.offline:
        check_graph_files(runner.files)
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
    loops = [m for m in result.modes if m.kind == "loop"]
    for found in (mode, *loops):
        say(f"      {found.kind} mode {found.wn_rad_s:.4f} rad/s, zeta {found.zeta:.4f}")
    say("[3/5] recommending a shaper ...")
    band = band_of(mode, args.wn_fraction)
    recommendation = recommend_shaper(band, args.tolerance, dt)
    multimode = None
    if loops:
        multimode = multimode_design(
            recommendation, mode, loops, args.wn_fraction, runner.shaper_of
        )
    commissioned = dict(recommendation.params if multimode is None else multimode.params)
    (folder / "commissioned_shaper.yaml").write_text(
        params_file_text(commissioned, mode, loops, source)
    )
    nominal = {**recommendation.params, **NOMINAL}  # the same design, for the nominal mode
    say(f"      {commissioned}")
    shapers = {"commissioned": commissioned, "unshaped": {"type": "none"}, "nominal": nominal}
    if multimode is not None:
        shapers["structural_only"] = dict(recommendation.params)
    verified: dict[str, RunSignals] = {}
    for index, (name, shaper) in enumerate(shapers.items()):
        say(f"{'[4/5] verifying' if index == 0 else '[5/5] comparing'}: {name} run ...")
        verified[name] = runner.verify(name, shaper)
    runs = {name: verified[name] for name in RUN_ORDER if name in verified}
    rows = verification_rows(runs, shapers)
    without = None
    if multimode is not None:  # the window the others would share without the longest shaper
        without = verification_rows({k: v for k, v in runs.items() if k != "commissioned"}, shapers)
    plot_comparison(runs, folder / "comparison.png")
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
    (folder / "summary.json").write_text(json_text(summary) + "\n")
    (folder / "report.md").write_text(
        commission_report(args, result, summary, recommendation.type, multimode)
    )
    if args.json:
        print(json_text(summary))
    else:
        print(modes_table({"excitation": result}))
        print()
        print(verification_table(rows))
        print(f"\nwritten: {folder}/ (report.md, commissioned_shaper.yaml, figures)")
    return 0


def verification_rows(
    runs: Mapping[str, RunSignals], shapers: Mapping[str, Mapping[str, Any]]
) -> dict[str, dict[str, Any]]:
    """Each run's residual in the window ``runs`` share, and what it removes of the unshaped."""
    from shaped_control.core.metrics import compare_metrics, reduction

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


def verification_table(rows: Mapping[str, Mapping[str, Any]]) -> str:
    """The verification, one line per run: each shaper's delay beside what it removes."""
    header = (
        f"{'run':<16} {'type':<6} {'delay [s]':>9} {'|x2-x1| [mm]':>13} {'removed':>8} "
        f"{'|x2-target| [mm]':>17} {'peak |u| [N]':>13}"
    )
    lines = [header, "-" * len(header)]
    for name, row in rows.items():
        removed = row["removed_fraction"]
        share = "-" if removed is None else f"{100 * removed:.1f} %"
        lines.append(
            f"{name:<16} {row['shaper']['type']:<6} {row['shaper_delay_s']:>9.3f} "
            f"{1e3 * row['residual_vibration_m']:>13.3f} {share:>8} "
            f"{1e3 * row['residual_deviation_m']:>17.3f} {row['peak_effort_n']:>13.2f}"
        )
    return "\n".join(lines)


def commission_report(
    args: argparse.Namespace,
    result: Identification,
    summary: Mapping[str, Any],
    recommended_type: str,
    multimode: MultiModeDesign | None,
) -> str:
    """The Markdown report of the whole chain."""
    from shaped_control.identify_cli import modes_table

    mode, band, rows = summary["identified"], summary["band"], summary["verification"]
    recommended = summary["recommended"]
    window = rows["unshaped"]["window_s"]
    lines = [
        "# Commissioning report",
        "",
        f"Excitation: `{args.params_file}` {' '.join(args.param)} ({summary['excitation']}).",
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
        f"For the structural mode {mode['wn_rad_s']:.4f} rad/s, zeta {mode['zeta']:.4f}: band "
        f"{band['wn_rad_s'][0]:.3f} to {band['wn_rad_s'][1]:.3f} rad/s, zeta "
        f"{band['zeta'][0]:.4f} to {band['zeta'][1]:.4f}, tolerance {args.tolerance:g}: "
        f"`{recommended['params']}` ({recommended['duration_s']:.3f} s, worst vibration in "
        f"the band {100 * recommended['worst_vibration']:.2f} %).",
        "",
        *_multimode_lines(recommended_type, recommended["duration_s"], multimode),
        f"Written to `commissioned_shaper.yaml`: `{summary['commissioned']}`.",
        "",
        "## Verification (the paper's move, same machine)",
        "",
        f"Residual window shared by the {len(rows)} runs: {window[0]:.3f} to {window[1]:.3f} s "
        "(it opens when the longest shaper has finished). "
        f"Nominal: `{summary['nominal']}`.",
        "",
        "```",
        verification_table(rows),
        "```",
        "",
        *_without_multimode_lines(rows, summary["without_multimode"]),
        "![comparison](comparison.png)",
        "",
    ]
    return "\n".join(lines)


def _multimode_lines(
    recommended_type: str, structural_s: float, multimode: MultiModeDesign | None
) -> list[str]:
    """The report's paragraph on the loop modes: shaped how, what it leaves, what it costs."""
    if multimode is None:
        return ["No loop mode identified: the commissioned shaper is the structural one.", ""]
    chosen = multimode.params["type"]
    why = (
        "the recommended type"
        if chosen == recommended_type
        else f"not the recommended {recommended_type}: this whole shaper is shorter"
    )
    lines = [
        "## Multi-mode shaper (the loop's own modes)",
        "",
        "Each identified loop mode is shaped as an extra mode, convolved with the structural "
        "design; the shaper node shapes every extra mode with the same type, so the type is "
        f"the one, of those meeting the structural band, whose whole shaper is shortest: "
        f"{chosen} ({why}). It lasts {multimode.shaper.duration_s:.3f} s against "
        f"{structural_s:.3f} s for the structural design alone: every move ends "
        f"{multimode.shaper.duration_s - structural_s:.3f} s later.",
        "",
        "| mode | wn [rad/s] | zeta | band [rad/s] | worst V in the band |",
        "|---|---|---|---|---|",
    ]
    for covered in multimode.covered:
        low, high = covered.band.wn_low_rad_s, covered.band.wn_high_rad_s
        lines.append(
            f"| {covered.kind} | {covered.mode.wn_rad_s:.4f} | {covered.mode.zeta:.4f} | "
            f"{low:.3f} to {high:.3f} | {100 * covered.worst_vibration:.2f} % |"
        )
    lines.append("")
    lines += [f"- {name} set apart: {why}" for name, why in multimode.set_apart.items()]
    return [*lines, ""] if multimode.set_apart else lines


def _without_multimode_lines(
    rows: Mapping[str, Mapping[str, Any]], without: Mapping[str, Mapping[str, Any]] | None
) -> list[str]:
    """What the window would say without the multi-mode run (it opens earlier)."""
    if without is None:
        return []
    window, structural = without["unshaped"]["window_s"], without["structural_only"]
    return [
        f"Without the multi-mode run the other three would share a window from {window[0]:.3f} "
        f"s (the end of the structural shaper): there the structural design leaves "
        f"{1e3 * structural['residual_vibration_m']:.2f} mm, "
        f"{100 * structural['removed_fraction']:.1f} % removed (the loop mode still rings); "
        "the multi-mode shaper is still shaping then, so only the shared window above "
        "compares all four.",
        "",
    ]
