"""``shaped-control identify BAG...``: the lightly damped modes of recorded runs.

For each bag: read the controller's effort, the measured x1 and (if recorded) the
accelerometer on the tool; identify the modes (``core.identify``); print a table with
each mode's frequency, damping, their uncertainty, its kind (structural or loop) and
the signals that saw it; say plainly what could not be seen and why; write a figure
with the spectra of the quiet segments and the fit, the modes marked.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from shaped_control.core.errors import ConfigError, ShapedControlError, require_positive
from shaped_control.core.identify import (
    DEFAULT_MAX_WN_RAD_S,
    DETECTABILITY_THRESHOLD,
    MIN_SEGMENT_S,
    UNITS,
    Identification,
    identify,
)
from shaped_control.report import json_text

#: Colours of the signals in the figure.
_COLOURS = {"effort": "tab:red", "x1": "tab:blue", "imu": "tab:green"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``identify`` to ``parser``."""
    parser.add_argument("bags", nargs="+", metavar="BAG", help="MCAP file or rosbag2 folder")
    parser.add_argument(
        "--signals", default=None, metavar="LIST",
        help="comma-separated signals to fit: effort, x1, imu (default: every one recorded)",
    )  # fmt: skip
    add_max_wn_argument(parser)
    parser.add_argument(
        "--min-segment-s", type=float, default=MIN_SEGMENT_S, metavar="S",
        help=f"shortest quiet segment used [s] (default {MIN_SEGMENT_S:g})",
    )  # fmt: skip
    parser.add_argument(
        "--plots", metavar="DIR", help="folder for the PNGs (default: the first bag's folder)"
    )
    parser.add_argument("--no-plots", action="store_true", help="write no figures")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def add_max_wn_argument(parser: argparse.ArgumentParser) -> None:
    """``--max-wn``: the top of the band identification searches (identify, commission)."""
    parser.add_argument(
        "--max-wn", type=float, default=DEFAULT_MAX_WN_RAD_S, metavar="RAD_S",
        help=f"top of the band searched [rad/s] (default {DEFAULT_MAX_WN_RAD_S:g})",
    )  # fmt: skip


def parse_signals(text: str | None) -> list[str] | None:
    """``effort,x1`` as a list (None: every signal recorded); unknown names refused."""
    if text is None:
        return None
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in UNITS]
    if unknown or not names:
        raise ConfigError(
            f"--signals {text!r}: {', '.join(unknown) or 'no signal'} is not a signal: "
            "expected a comma-separated list of " + ", ".join(UNITS)
        )
    return names


def identify_bag(
    bag: str | Path, use: Sequence[str] | None, max_wn: float, min_segment_s: float
) -> Identification:
    """Identify one bag; every failure is a one-line error that names the bag."""
    from shaped_control.bag.identification import load_identification

    signals, _ = load_identification(bag)
    if use is not None and "imu" in use and signals.imu is None:
        raise ConfigError(
            f"bag {bag} has no /plant/imu: record a run with plant.imu_enabled (the "
            "commissioning scenario does), or leave imu out of --signals"
        )
    try:
        return identify(signals, use=use, max_wn_rad_s=max_wn, min_segment_s=min_segment_s)
    except ShapedControlError as error:
        raise ConfigError(f"bag {bag}: {error}") from None


def modes_table(results: dict[str, Identification]) -> str:
    """Plain-text table: one row per mode of each run."""
    header = (
        f"{'run':<24} {'kind':<12} {'wn [rad/s]':>18} {'zeta':>18} {'unexplained':>11}  "
        f"detectability (>= {DETECTABILITY_THRESHOLD:g}: seen)"
    )
    lines = [header, "-" * len(header)]
    for name, result in results.items():
        if not result.modes:
            lines.append(f"{name:<24} (no lightly damped mode detected)")
        for mode in result.modes:
            share = "-" if mode.unexplained is None else f"{100 * mode.unexplained:.0f} %"
            seen = ", ".join(
                f"{signal} {d.detectability:.3g}" for signal, d in mode.detections.items()
            )
            lines.append(
                f"{name:<24} {mode.kind:<12} "
                f"{f'{mode.wn_rad_s:.4f} +- {mode.wn_std:.4f}':>18} "
                f"{f'{mode.zeta:.4f} +- {mode.zeta_std:.4f}':>18} {share:>11}  {seen}"
            )
    return "\n".join(lines)


def plot_identification(result: Identification, title: str, path: Path) -> Path:
    """The quiet segments' spectra (each signal) and the fit in time, the modes marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(result.fit)
    fig, axes = plt.subplots(
        len(names) + 1, 1, figsize=(9, 2.4 * (len(names) + 1) + 1), constrained_layout=True
    )
    spectrum, *fits = axes
    for name in names:
        segments = result.fit[name]
        n = 8 * max(y.size for _, y, _ in segments)  # zero-padded: a smooth spectrum
        power = np.zeros(n // 2 + 1)
        for _, y, _ in segments:
            padded = np.zeros(n)
            padded[: y.size] = (y - np.mean(y)) * np.hanning(y.size)
            power += np.abs(np.fft.rfft(padded)) ** 2
        omega = 2 * np.pi * np.fft.rfftfreq(n, result.sample_s)
        peak = power[1:].max() if power[1:].size and power[1:].max() > 0 else 1.0
        spectrum.semilogy(omega[1:], power[1:] / peak, color=_COLOURS[name], label=name)
    for mode in result.modes:
        style = "-" if mode.kind == "structural" else "--"
        spectrum.axvline(mode.wn_rad_s, color="k", linestyle=style, linewidth=0.9)
        spectrum.annotate(
            f"{mode.kind} {mode.wn_rad_s:.2f} rad/s, zeta {mode.zeta:.3f}",
            (mode.wn_rad_s, 1.0), rotation=90, fontsize=7, va="top", ha="right",
        )  # fmt: skip
    low, high = result.band_rad_s
    shown = max((4.0 * mode.wn_rad_s for mode in result.modes), default=high)
    spectrum.set_xlim(0.0, min(high, shown))
    spectrum.axvspan(0.0, low, color="0.9")
    spectrum.set_xlabel("frequency [rad/s]")
    spectrum.set_ylabel("power (each signal\nto its peak)")
    spectrum.set_title(title)
    spectrum.legend(loc="upper right", fontsize="small")
    for ax, name in zip(fits, names, strict=True):
        for i, (t, y, model) in enumerate(result.fit[name]):
            ax.plot(t, y, color=_COLOURS[name], linewidth=0.8, label="data" if i == 0 else None)
            ax.plot(t, model, color="k", linewidth=0.6, linestyle=":",
                    label="fit" if i == 0 else None)  # fmt: skip
        ax.set_ylabel(f"{name} [{UNITS[name]}]")
        ax.set_xlabel("time [s] (quiet segments, filtered and decimated)")
        ax.legend(loc="upper right", fontsize="small")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> int:
    """Handler of ``shaped-control identify``."""
    from shaped_control.cli import bag_labels
    from shaped_control.report import file_name, plot_folder

    use = parse_signals(args.signals)
    require_positive("--max-wn", args.max_wn)
    require_positive("--min-segment-s", args.min_segment_s)
    folder = None if args.no_plots else plot_folder(args.plots, args.bags)
    labels = bag_labels(args.bags)
    results: dict[str, Identification] = {}
    for index, (bag, label) in enumerate(zip(args.bags, labels, strict=True), start=1):
        print(f"[{index}/{len(args.bags)}] {label}: identifying ...", file=sys.stderr, flush=True)
        results[label] = identify_bag(bag, use, args.max_wn, args.min_segment_s)
    written = []
    if folder is not None:
        for label, result in results.items():
            path = folder / f"{file_name(label)}_identify.png"
            written.append(plot_identification(result, f"{label}: identified modes", path))
    if args.json:
        keyed = dict(zip(args.bags, results.values(), strict=True))
        print(json_text({bag: result.to_dict() for bag, result in keyed.items()}))
        return 0
    print(modes_table(results))
    for label, result in results.items():
        print(f"\n{label}:")
        for line in result.statements():
            print(f"  {line}")
    for path in written:
        print(f"plot: {path}")
    return 0
