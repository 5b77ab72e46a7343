"""`shaped-control recommend`: the shortest shaper for an uncertainty band, explained.

Parses the band and the tolerance, calls ``core.recommend.recommend_shaper``, prints a
table of the candidates (one per type) and writes a run folder ``<out>/<UTC time>-recommend/``
with ``report.md``, ``sensitivity.png`` and ``recommendation.json``. ``--write FILE`` writes
a params file: the shaper section alone, or, with ``--params-file SCENARIO``, the whole
scenario with its shaper section replaced.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import yaml

from shaped_control.config import ROS_PARAMETERS, load_params_file, resolve_run, scenario_path
from shaped_control.core.errors import ConfigError, require_positive, require_range
from shaped_control.core.parameters import PARAMETERS
from shaped_control.core.recommend import Band, Candidate, Design, Recommendation, recommend_shaper
from shaped_control.core.shapers import Shaper
from shaped_control.report import json_text

#: The parameter table's default control period: the period judged without --dt.
DEFAULT_DT_S = next(p.default for p in PARAMETERS if p.name == "control_period_s")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `recommend`."""
    band = parser.add_argument_group("the band (give --wn with --wn-band, or --wn-range)")
    band.add_argument("--wn", type=float, help="nominal natural frequency [rad/s]")
    band.add_argument(
        "--wn-band", type=float, metavar="FRACTION",
        help="relative uncertainty of wn: 0.3 is wn (1 +- 30 %%)",
    )  # fmt: skip
    band.add_argument(
        "--wn-range", type=float, nargs=2, metavar=("LOW", "HIGH"),
        help="the band of wn itself [rad/s] (instead of --wn and --wn-band)",
    )  # fmt: skip
    band.add_argument("--zeta", type=float, help="nominal damping ratio")
    band.add_argument(
        "--zeta-range", type=float, nargs=2, metavar=("LOW", "HIGH"),
        help="the band of damping (default: --zeta alone)",
    )  # fmt: skip
    parser.add_argument(
        "--tolerance", type=float, default=0.05,
        help="largest residual vibration allowed over the band, a fraction (default 0.05)",
    )  # fmt: skip
    timing = parser.add_mutually_exclusive_group()
    timing.add_argument(
        "--dt", type=float, metavar="S",
        help="judge each shaper as the node runs it, realised at this control period [s] "
        f"(default: the scenario's control_period_s, else {DEFAULT_DT_S:g})",
    )  # fmt: skip
    timing.add_argument(
        "--continuous", action="store_true", help="judge the continuous-time shapers instead"
    )
    parser.add_argument(
        "--params-file", metavar="SCENARIO",
        help="a scenario (name or file): its control period is judged, and --write writes "
        "the whole scenario with the recommended shaper section",
    )  # fmt: skip
    parser.add_argument(
        "--write", metavar="FILE",
        help="write a ROS 2 params file: the shaper section (or the whole --params-file "
        "scenario) with the recommended shaper",
    )  # fmt: skip
    parser.add_argument(
        "--out", default="runs", help="parent folder of the run folder (default: runs)"
    )
    parser.add_argument("--json", action="store_true", help="print the recommendation as JSON")


def band_from(args: argparse.Namespace) -> Band:
    """The band the options describe; ConfigError naming the option that is missing or bad."""
    if args.wn_range is not None:
        if args.wn is not None or args.wn_band is not None:
            raise ConfigError("--wn-range replaces --wn and --wn-band: give one or the other")
        low, high = args.wn_range
    else:
        if args.wn is None or args.wn_band is None:
            raise ConfigError("the band needs --wn and --wn-band (or --wn-range LOW HIGH)")
        wn = require_positive("--wn", args.wn)
        fraction = require_range("--wn-band", args.wn_band, 0.0, 1.0, high_open=True)
        low, high = wn * (1.0 - fraction), wn * (1.0 + fraction)
    require_positive("--wn-range LOW" if args.wn_range else "--wn", low)
    if high < low:
        raise ConfigError(f"--wn-range {low:g} {high:g}: HIGH is below LOW")
    if args.zeta_range is not None:
        zeta_low, zeta_high = args.zeta_range
        require_range("--zeta-range LOW", zeta_low, 0.0, 1.0, high_open=True)
        require_range("--zeta-range HIGH", zeta_high, 0.0, 1.0, high_open=True)
        if zeta_high < zeta_low:
            raise ConfigError(f"--zeta-range {zeta_low:g} {zeta_high:g}: HIGH is below LOW")
    elif args.zeta is None:
        raise ConfigError("the band needs --zeta (or --zeta-range LOW HIGH)")
    else:
        zeta_low = zeta_high = require_range("--zeta", args.zeta, 0.0, 1.0, high_open=True)
    return Band(low, high, zeta_low, zeta_high)


def _period(args: argparse.Namespace, scenario_dt_s: float | None) -> float | None:
    """The control period judged (None: continuous time)."""
    if args.continuous:
        return None
    if args.dt is not None:
        period = next(p for p in PARAMETERS if p.name == "control_period_s")
        assert period.low is not None and period.high is not None
        return require_range("--dt", args.dt, period.low, period.high, low_open=period.low_open)
    return DEFAULT_DT_S if scenario_dt_s is None else scenario_dt_s


def shaper_section(recommendation: Recommendation) -> dict[str, Any]:
    """The params-file section of the shaper node that realises the recommendation."""
    return {"shaper": {ROS_PARAMETERS: dict(recommendation.params)}}


def params_text(recommendation: Recommendation, scenario: Path | None) -> str:
    """The params file --write writes: the shaper section, or the whole scenario with it."""
    r = recommendation
    judged = "continuous time" if r.dt_s is None else f"dt = {r.dt_s:g} s"
    header = (
        f"# shaped-control recommend: {r.type}, {r.duration_s:.4f} s, worst V "
        f"{100 * r.worst_vibration:.3f} % <= {100 * r.tolerance:g} % over wn "
        f"{r.band.wn_low_rad_s:g}..{r.band.wn_high_rad_s:g} rad/s, zeta "
        f"{r.band.zeta_low:g}..{r.band.zeta_high:g} ({judged})\n"
    )
    sections: dict[str, Any] = {}
    if scenario is not None:
        header += f"# the scenario {scenario} with its shaper section replaced\n"
        loaded = load_params_file(scenario)
        sections = {k: v for k, v in loaded.items() if k not in ("shaper", "/shaper")}
    sections.update(shaper_section(r))
    return header + yaml.safe_dump(sections, sort_keys=False, default_flow_style=False)


def _write(path: Path, text: str) -> None:
    """Write the params file, check that the configuration reads it back, say its warnings."""
    if path.is_dir():
        raise ConfigError(f"--write {str(path)!r} is a folder: expected a file name")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"--write {str(path)!r}: {error.strerror}") from None
    for warning in resolve_run([path]).warnings:
        print(f"warning: {path}: {warning}", file=sys.stderr)


def _percent(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{100 * value:.3f}"


def _design_text(candidate: Candidate) -> str:
    """The design of a candidate in a few words (what differs from the band's middle)."""
    params = candidate.params
    if not params:
        return candidate.note
    words = [f"wn {params['wn_rad_s']:.4g}", f"zeta {params['zeta']:.4g}"]
    for key, label in (("tolerance", "Vtol"), ("order", "order"), ("si_width", "width"),
                       ("si_zeta_spread", "spread")):  # fmt: skip
        if key in params:
            words.append(f"{label} {params[key]:.4g}")
    return ", ".join(words)


def candidates_table(recommendation: Recommendation) -> str:
    """One line per type: its best design, duration, worst V and whether it meets."""
    head = (
        f"{'type':<6} {'duration [s]':>12} {'worst V [%]':>11} {'meets':>5} {'searched':>8}  design"
    )
    lines = [head, "-" * len(head)]
    for c in recommendation.candidates:
        duration = "-" if not math.isfinite(c.duration_s) else f"{c.duration_s:.4f}"
        mark = "*" if c.type == recommendation.type else " "
        lines.append(
            f"{c.type + mark:<6} {duration:>12} {_percent(c.worst_vibration):>11} "
            f"{'yes' if c.meets else 'no':>5} {c.designs_searched:>8}  {_design_text(c)}"
        )
    return "\n".join(lines)


def summary_line(recommendation: Recommendation) -> str:
    """The recommendation in one sentence."""
    r = recommendation
    judged = "continuous time" if r.dt_s is None else f"realised at dt = {r.dt_s:g} s"
    return (
        f"recommended: {r.type} ({_design_text(next(c for c in r.candidates if c.type == r.type))}"
        f"), {r.duration_s:.4f} s, worst V {100 * r.worst_vibration:.3f} % <= "
        f"{100 * r.tolerance:g} % over wn {r.band.wn_low_rad_s:g}..{r.band.wn_high_rad_s:g} "
        f"rad/s, zeta {r.band.zeta_low:g}..{r.band.zeta_high:g} ({judged})"
    )


def _other_shapers(recommendation: Recommendation) -> dict[str, Shaper]:
    """The best shaper of every other type that was searched, labelled for the figure."""
    shapers = {}
    for c in recommendation.candidates:
        if c.type in (recommendation.type, "none") or not c.params:
            continue
        label = f"{c.type}: {c.duration_s:.3f} s, worst V {_percent(c.worst_vibration)} %"
        shapers[label] = Design(c.type, c.params).build()
    return shapers


def report_text(recommendation: Recommendation, figure: str, written: Path | None) -> str:
    """The Markdown report of the run folder."""
    r = recommendation
    lines = [
        "# Shaper recommendation",
        "",
        summary_line(r) + ".",
        "",
        f"Band: wn {r.band.wn_low_rad_s:g} to {r.band.wn_high_rad_s:g} rad/s, zeta "
        f"{r.band.zeta_low:g} to {r.band.zeta_high:g}; tolerance {100 * r.tolerance:g} %.",
        "Each type is designed over its own design space (design wn across the band, design "
        "zeta at the band's ends and middle, EI and SI design tolerances at or below the "
        "tolerance, zvdn orders 3 to 20); the table shows the shortest design of each type "
        "that meets the tolerance (else the one with the least worst V). Worst V is the "
        "largest over the band's frequencies and dampings"
        + ("." if r.dt_s is None else f", of the shaper realised at dt = {r.dt_s:g} s."),
        "",
        "```",
        candidates_table(r),
        "```",
        "",
        f"![sensitivity over the band]({figure})",
        "",
        "Impulses of the recommended shaper:",
        "",
        "| time [s] | amplitude |",
        "|---|---|",
        *(f"| {t:.6f} | {a:.6f} |" for t, a in zip(r.shaper.times_s, r.shaper.amplitudes,
                                                    strict=True)),
        "",
        "Shaper node parameters: "
        + ", ".join(f"`{k}: {v}`" for k, v in r.params.items()) + ".",
    ]  # fmt: skip
    if written is not None:
        lines += ["", f"Params file written: `{written}`."]
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    """Recommend, print, write the run folder and the params file."""
    from shaped_control.main_job import new_run_folder
    from shaped_control.sensitivity_figures import plot_recommendation

    band = band_from(args)
    tolerance = require_range(
        "--tolerance", args.tolerance, 0.0, 1.0, low_open=True, high_open=True
    )
    scenario = scenario_path(args.params_file) if args.params_file else None
    scenario_dt = resolve_run([scenario]).scenario.dt_s if scenario is not None else None
    dt_s = _period(args, scenario_dt)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {str(out)!r} is a file, not a folder")

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    recommendation = recommend_shaper(band, tolerance, dt_s, progress=say)
    written = None
    if args.write:
        written = Path(args.write)
        _write(written, params_text(recommendation, scenario))
    folder = new_run_folder(out, "recommend")
    figure = plot_recommendation(
        recommendation, _other_shapers(recommendation), folder / "sensitivity.png"
    )
    data = recommendation.to_dict()
    (folder / "recommendation.json").write_text(json_text(data) + "\n", encoding="utf-8")
    (folder / "report.md").write_text(report_text(recommendation, figure.name, written))
    if args.json:
        written_text = None if written is None else str(written)
        print(json_text({**data, "run_folder": str(folder), "written": written_text}))
        return 0
    print(candidates_table(recommendation))
    print()
    print(summary_line(recommendation))
    print(f"report: {folder / 'report.md'}")
    print(f"figure: {figure}")
    if written is not None:
        print(f"params file: {written}")
    return 0
