"""The report of `identify`: the identified modes of each run as a text table."""

from __future__ import annotations

from shaped_control.core.identify import DETECTABILITY_THRESHOLD, Identification


def identified_modes_table(results: dict[str, Identification]) -> str:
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
