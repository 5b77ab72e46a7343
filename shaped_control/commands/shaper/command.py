"""`shaped-control shaper`: design a shaper for one mode and print its impulses."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from shaped_control.commands._shared.options import (
    add_json_option,
    check_table_options,
    shaper_names,
)
from shaped_control.commands._shared.output import figure_path, json_text
from shaped_control.commands.shaper.compute import (
    DEFAULT_ORDER,
    DEFAULT_SI_WIDTH,
    DEFAULT_TOLERANCE,
    design,
    discrete_impulses,
    overlay_names,
    overlay_shapers,
)
from shaped_control.commands.shaper.figures import plot_sensitivity_overlay
from shaped_control.core.errors import ConfigError, require_range
from shaped_control.core.shapers import SHAPERS, Shaper, insensitivity_band

DESCRIPTION = "Design an input shaper for one mode and print its impulse sequence."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``shaper``."""
    parser.add_argument("type", nargs="?", help=", ".join(shaper_names(none=False)) + " or none")
    parser.add_argument("--wn", type=float, required=True, help="natural frequency [rad/s]")
    parser.add_argument("--zeta", type=float, required=True, help="damping ratio")
    parser.add_argument(
        "--tolerance", type=float, default=None,
        help=f"vibration tolerance of the EI shapers (default {DEFAULT_TOLERANCE})",
    )  # fmt: skip
    parser.add_argument(
        "--order", type=int, default=None,
        help=f"derivative constraints of zvdn (default {DEFAULT_ORDER}; 0 is ZV, 1 is ZVD)",
    )  # fmt: skip
    parser.add_argument(
        "--dt", type=float, default=None, help="also show the realisation at this sample period [s]"
    )
    parser.add_argument(
        "--band-tolerance", type=float, default=None,
        help="V level of the insensitivity band (default: the EI tolerance, else 0.05)",
    )  # fmt: skip
    parser.add_argument(
        "--si-width", type=float, default=DEFAULT_SI_WIDTH, metavar="W",
        help=f"si: the band wn (1 +- W/2) where V <= tolerance (default {DEFAULT_SI_WIDTH})",
    )  # fmt: skip
    parser.add_argument(
        "--si-zeta-spread", type=float, default=0.0, metavar="S",
        help="si: the band of damping zeta +- S (default 0)",
    )  # fmt: skip
    parser.add_argument(
        "--plot", metavar="FILE",
        help="write a figure overlaying the sensitivity curves (V against wn / design wn) of "
        "the shaper and of --types, with their durations and insensitivity bands",
    )  # fmt: skip
    parser.add_argument(
        "--types", metavar="T1,T2,...",
        help="with --plot: more shaper types to overlay, e.g. zv,zvd,ei,si (same wn, zeta)",
    )  # fmt: skip
    add_json_option(parser, 'print {"amplitudes": [...], "times": [...]}')


def _options(args: argparse.Namespace) -> dict[str, Any]:
    """The design options of ``args``, as ``compute.design`` takes them."""
    return {
        "tolerance": args.tolerance, "order": args.order,
        "si_width": args.si_width, "si_zeta_spread": args.si_zeta_spread,
    }  # fmt: skip


#: The options that name a parameter of the table, checked by its row.
TABLE_OPTIONS = {
    "--wn": ("shaper", "wn_rad_s"),
    "--zeta": ("shaper", "zeta"),
    "--tolerance": ("shaper", "tolerance"),
    "--order": ("shaper", "order"),
    "--si-width": ("shaper", "si_width"),
    "--si-zeta-spread": ("shaper", "si_zeta_spread"),
    "--dt": ("controller", "control_period_s"),
}


def run(args: argparse.Namespace) -> int:
    """Design the shaper of ``args``; print its impulses (and write the overlay figure)."""
    check_table_options(args, TABLE_OPTIONS)
    if args.type is None:
        if not (args.plot and args.types):
            raise ConfigError("give a shaper type, or --plot FILE with --types zv,zvd,...")
        level = DEFAULT_TOLERANCE if args.band_tolerance is None else args.band_tolerance
        require_range("--band-tolerance", level, 0.0, 1.0, low_open=True, high_open=True)
        print(f"plot: {_plot(args, None, level)}")
        return 0
    if args.types and not args.plot:
        raise ConfigError("--types needs --plot FILE (it chooses the curves of the figure)")
    name = args.type.lower()
    spec = SHAPERS.get(name)
    if spec is not None and args.order is not None and not spec.uses_order:
        print(f"note: --order applies to zvdn only; {name} ignores it", file=sys.stderr)
    if spec is not None and args.tolerance is not None and not spec.uses_tolerance:
        print(
            f"note: --tolerance applies to the EI shapers only; {name} ignores it", file=sys.stderr
        )
    order = DEFAULT_ORDER if args.order is None and name == "zvdn" else args.order
    shaper = design(name, args.wn, args.zeta, **{**_options(args), "order": order})
    level = args.band_tolerance
    if level is None:
        uses_tolerance = spec is not None and spec.uses_tolerance
        level = _tolerance(args) if uses_tolerance else DEFAULT_TOLERANCE
    require_range("--band-tolerance", level, 0.0, 1.0, low_open=True, high_open=True)
    out: dict[str, Any] = {"amplitudes": list(shaper.amplitudes), "times": list(shaper.times_s)}
    if args.dt is not None:
        out["discrete"] = discrete_impulses(shaper, args.dt)
    plot = None if args.plot is None else _plot(args, shaper, level)
    if args.json:
        print(json_text(out, indent=None))
        return 0
    print("\n".join(_impulse_lines(args, shaper, level, out.get("discrete"))))
    if plot is not None:
        print(f"plot: {plot}")
    return 0


def _tolerance(args: argparse.Namespace) -> float:
    """The EI tolerance that ``args`` design with (``--tolerance`` or the table's default)."""
    return DEFAULT_TOLERANCE if args.tolerance is None else args.tolerance


def _impulse_lines(
    args: argparse.Namespace, shaper: Shaper, level: float, discrete: dict[str, Any] | None
) -> list[str]:
    """The text of ``shaper``: its impulses, duration, band and realisation at ``--dt``."""
    lines = [
        f"{shaper.name.upper()} shaper for wn = {args.wn:g} rad/s, zeta = {args.zeta:g}",
        f"{'impulse':>8}  {'time [s]':>10}  {'amplitude':>10}",
    ]
    for i, (t, a) in enumerate(zip(shaper.times_s, shaper.amplitudes, strict=True), start=1):
        lines.append(f"{i:>8}  {t:>10.4f}  {a:>10.4f}")
    lines.append(f"duration {shaper.duration_s:.4f} s")
    band = insensitivity_band(shaper, level)
    lines.append(
        f"insensitivity at V <= {100 * level:g}%: "
        f"{band.low_ratio:.3f} .. {band.high_ratio:.3f} of wn (width {band.width:.3f})"
    )
    if discrete is not None:
        pairs = ", ".join(
            f"{a:.4f}@{n}" for a, n in zip(discrete["amplitudes"], discrete["delays"], strict=True)
        )
        lines.append(f"at dt = {args.dt:g} s: {pairs} (amplitude@sample delay)")
    return lines


def _plot(args: argparse.Namespace, first: Shaper | None, level: float) -> Path:
    """Overlay the sensitivity curves of the shaper and of --types, written to --plot."""
    names = overlay_names(args.types)
    shapers = overlay_shapers(first, names, args.wn, args.zeta, **_options(args))
    path = figure_path("--plot", Path(args.plot), "sensitivity")
    return plot_sensitivity_overlay(shapers, level, path)
