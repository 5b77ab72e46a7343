"""The report of `identify`: the identified modes of each run as a text table."""

from __future__ import annotations

from shaped_control.commands._shared.output import legend
from shaped_control.core.formatting import UNDETERMINED, estimate, number
from shaped_control.core.identify import DETECTABILITY_THRESHOLD, Identification

#: What the columns of the table mean, printed under it.
COLUMNS = {
    "kind": "structural (the plant's hidden mode), loop (one the feedback makes) or "
    "unclassified (the effort or x1 not used)",
    "wn, zeta": f"the estimate ± one standard deviation; {UNDETERMINED}: the run does not "
    "determine it",
    "unexplained": "the share of the mode's response that the measured mass's own model "
    "cannot explain: high for a hidden (structural) mode, low for a loop mode",
    "detectability": "per signal, the mode's amplitude over its standard error (a "
    "signal-to-noise ratio)",
}


def identified_modes_table(results: dict[str, Identification]) -> str:
    """Plain-text table: one row per mode of each run, and what its columns mean."""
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
                f"{signal} {number(d.detectability, 3)}" for signal, d in mode.detections.items()
            )
            lines.append(
                f"{name:<24} {mode.kind:<12} "
                f"{estimate(mode.wn_rad_s, mode.wn_std):>18} "
                f"{estimate(mode.zeta, mode.zeta_std):>18} {share:>11}  {seen}"
            )
    return "\n".join([*lines, "", legend(COLUMNS)])
