"""The metrics of runs side by side, as text: the summary table and what shaping bought."""

from __future__ import annotations

from collections.abc import Callable, Mapping

from shaped_control.core.metrics import Metrics

#: Rows of the summary table: (label, unit, getter); a getter may give None (not known).
_ROWS: tuple[tuple[str, str, Callable[[Metrics], float | None]], ...] = (
    ("m1 rms error vs raw ref", "mm", lambda m: 1e3 * m.m1.rms_error),
    ("m1 max error vs raw ref", "mm", lambda m: 1e3 * m.m1.max_error),
    ("m1 rms error vs shaped ref", "mm", lambda m: 1e3 * m.m1.rms_error_shaped),
    ("m1 max error vs shaped ref", "mm", lambda m: 1e3 * m.m1.max_error_shaped),
    ("m2 rms error vs raw ref", "mm", lambda m: 1e3 * m.m2.rms_error),
    ("m2 max error vs raw ref", "mm", lambda m: 1e3 * m.m2.max_error),
    ("m2 rms error vs shaped ref", "mm", lambda m: 1e3 * m.m2.rms_error_shaped),
    ("m2 max error vs shaped ref", "mm", lambda m: 1e3 * m.m2.max_error_shaped),
    ("m2 residual deflection |x2-x1|", "mm", lambda m: 1e3 * m.residual.residual_vibration),
    ("m2 residual tool |x2-target|", "mm", lambda m: 1e3 * m.residual.residual_deviation),
    ("peak |u| applied", "N", lambda m: m.effort.peak),
    ("peak |command| before clamp", "N", lambda m: m.effort.peak_command),
    ("saturated", "ms", lambda m: m.effort.saturated_ms),
    ("saturated", "%", lambda m: 100.0 * m.effort.saturated_fraction),
    ("shaper delay (its time cost)", "s", lambda m: m.shaper_delay_s),
)


def summary_table(results: Mapping[str, Metrics]) -> str:
    """A plain-text table: one column per run, one row per metric."""
    names = list(results)
    label_width = max(len(f"{label} [{unit}]") for label, unit, _ in _ROWS)
    widths = [max(10, len(name)) for name in names]
    header = (
        " " * label_width + "  " + "  ".join(n.rjust(w) for n, w in zip(names, widths, strict=True))
    )
    lines = [header, "-" * len(header)]
    for label, unit, get in _ROWS:
        values = [get(results[n]) for n in names]
        cells = [
            ("-" if value is None else f"{value:.3f}").rjust(w)
            for value, w in zip(values, widths, strict=True)
        ]
        lines.append(f"{label} [{unit}]".ljust(label_width) + "  " + "  ".join(cells))
    lines.append(window_line(results))
    return "\n".join(lines)


def window_line(results: Mapping[str, Metrics]) -> str:
    """Where the table's figures were measured: one line (the windows, if they differ)."""
    windows = {m.residual.window_s for m in results.values()}
    durations = {m.duration_s for m in results.values()}
    residual = "; ".join(f"{a:.3f} to {b:.3f} s" for a, b in sorted(windows))
    duration = "; ".join(f"{a:.3f} to {b:.3f} s" for a, b in sorted(durations))
    shared = "shared " if len(results) > 1 and len(windows) == 1 else ""
    return f"{shared}residual window {residual}; errors, effort and saturation over {duration}"


def shaping_effect(results: Mapping[str, Metrics]) -> list[str]:
    """One sentence per shaped run that has its unshaped twin (``X_unshaped`` and ``X_...``).

    Each says what the shaper buys (the residual deflection it removes) and what it costs
    (its delay).
    """
    lines = []
    for name, base in results.items():
        if not name.endswith("_unshaped"):
            continue
        stem = name.removesuffix("_unshaped")
        before = base.residual.residual_vibration
        for other, shaped in results.items():
            if other == name or not other.startswith(stem + "_") or before <= 0.0:
                continue
            after = shaped.residual.residual_vibration
            lines.append(
                f"{other}: residual vibration of m2 {1e3 * after:.1f} mm against "
                f"{1e3 * before:.1f} mm in {name}, {100 * (1 - after / before):.0f} % less, "
                f"for {shaped.shaper_delay_s:.3f} s of shaper delay"
            )
    return lines
