"""`shaped-control recommend`: the shortest shaper for an uncertainty band, explained.

Parses the band and the tolerance, calls ``core.recommend.recommend_shaper``, prints a
table of the candidates (one per type) and writes a run folder ``<out>/<UTC time>-recommend/``
with ``report.md``, ``sensitivity.png`` and ``recommendation.json``. ``--write FILE`` writes
a params file: the shaper section alone, or, with ``--params-file SCENARIO``, the whole
scenario with its shaper section replaced.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shaped_control.commands._shared.options import (
    add_json_option,
    add_out_option,
    add_params_file_option,
    check_table_options,
    shaper_names,
)
from shaped_control.commands._shared.output import json_text, progress
from shaped_control.commands._shared.run_folder import check_out, new_run_folder
from shaped_control.commands.recommend.compute import other_shapers
from shaped_control.commands.recommend.figures import plot_recommendation
from shaped_control.commands.recommend.report import (
    candidates_table,
    recommended_params_text,
    report_markdown,
    summary_line,
)
from shaped_control.config import resolve_run, scenario_path
from shaped_control.core.errors import ConfigError, require_range
from shaped_control.core.parameters import parameter
from shaped_control.core.recommend import Band, recommend_shaper

#: The parameter table's default control period: the period judged without --dt.
DEFAULT_DT_S = parameter("controller", "control_period_s").default
#: The closed-form types of the registry (si is designed numerically: said apart).
_CLOSED_FORM = [name for name in shaper_names(none=False) if name != "si"]

DESCRIPTION = (
    f"Search every shaper type ({', '.join(_CLOSED_FORM[:-1])}, {_CLOSED_FORM[-1]} and "
    "numerically designed Specified-Insensitivity shapers, si) over a design space of its own, "
    "measure each design's worst residual vibration over the band of wn and zeta, and "
    "recommend the shortest that keeps it within --tolerance. Writes a run folder "
    "(report.md, sensitivity.png, recommendation.json) and, with --write, a params file."
)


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
    add_params_file_option(
        parser,
        "a scenario (name or file): its control period is judged, and --write writes "
        "the whole scenario with the recommended shaper section",
    )
    parser.add_argument(
        "--write", metavar="FILE",
        help="write a ROS 2 params file: the shaper section (or the whole --params-file "
        "scenario) with the recommended shaper",
    )  # fmt: skip
    add_out_option(parser)
    add_json_option(parser, "print the recommendation as JSON")


#: The options that name a parameter of the table, checked by its row.
TABLE_OPTIONS = {
    "--wn": ("shaper", "wn_rad_s"),
    "--wn-range": ("shaper", "wn_rad_s"),
    "--zeta": ("shaper", "zeta"),
    "--zeta-range": ("shaper", "zeta"),
    "--dt": ("controller", "control_period_s"),
}


def band_from(args: argparse.Namespace) -> Band:
    """The band the options describe; ConfigError naming the option that is missing or bad."""
    check_table_options(args, TABLE_OPTIONS)
    if args.wn_range is not None:
        if args.wn is not None or args.wn_band is not None:
            raise ConfigError("--wn-range replaces --wn and --wn-band: give one or the other")
        low, high = args.wn_range
    else:
        if args.wn is None or args.wn_band is None:
            raise ConfigError("the band needs --wn and --wn-band (or --wn-range LOW HIGH)")
        wn = args.wn
        fraction = require_range("--wn-band", args.wn_band, 0.0, 1.0, high_open=True)
        low, high = wn * (1.0 - fraction), wn * (1.0 + fraction)
    if high < low:
        raise ConfigError(f"--wn-range {low:g} {high:g}: HIGH is below LOW")
    if args.zeta_range is not None:
        zeta_low, zeta_high = args.zeta_range
        if zeta_high < zeta_low:
            raise ConfigError(f"--zeta-range {zeta_low:g} {zeta_high:g}: HIGH is below LOW")
    elif args.zeta is None:
        raise ConfigError("the band needs --zeta (or --zeta-range LOW HIGH)")
    else:
        zeta_low = zeta_high = args.zeta
    return Band(low, high, zeta_low, zeta_high)


def _period(args: argparse.Namespace, scenario_dt_s: float | None) -> float | None:
    """The control period judged (None: continuous time)."""
    if args.continuous:
        return None
    if args.dt is not None:
        return args.dt  # checked by band_from, with the other table options
    return DEFAULT_DT_S if scenario_dt_s is None else scenario_dt_s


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


def run(args: argparse.Namespace) -> int:
    """Recommend, print, write the run folder and the params file."""
    band = band_from(args)
    tolerance = require_range(
        "--tolerance", args.tolerance, 0.0, 1.0, low_open=True, high_open=True
    )
    scenario = scenario_path(args.params_file) if args.params_file else None
    scenario_dt = resolve_run([scenario]).scenario.dt_s if scenario is not None else None
    dt_s = _period(args, scenario_dt)
    out = Path(args.out)
    check_out(out)
    recommendation = recommend_shaper(band, tolerance, dt_s, progress=progress)
    written = None
    if args.write:
        written = Path(args.write)
        _write(written, recommended_params_text(recommendation, scenario))
    folder = new_run_folder(out, "recommend")
    figure = plot_recommendation(
        recommendation, other_shapers(recommendation), folder / "sensitivity.png"
    )
    data = recommendation.to_dict()
    (folder / "recommendation.json").write_text(json_text(data) + "\n", encoding="utf-8")
    (folder / "report.md").write_text(report_markdown(recommendation, figure.name, written))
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
