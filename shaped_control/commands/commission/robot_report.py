"""The report of `commission --robot`: the verification table and the Markdown of the run."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from shaped_control.commands._shared.tables import markdown_table
from shaped_control.commands.identify.report import identified_modes_table
from shaped_control.core.identify import Identification


def _share(value: float) -> str:
    return f"{100 * value:.1f} %"


def robot_table(summary: Mapping[str, Any]) -> str:
    """The identified mode, then one line per verified move: delay beside the reduction."""
    excitation, verification = summary["excitation"], summary["verification"]
    mode = excitation["identified"]
    lines = [
        f"identified: wn {mode['wn_rad_s']:.4f} +- {mode['wn_std_rad_s']:.4f} rad/s, zeta "
        f"{mode['zeta']:.4f} +- {mode['zeta_std']:.4f}, wd {mode['wd_rad_s']:.4f} rad/s",
    ]
    if excitation["truth_wd_rad_s"] is not None:
        lines.append(
            f"payload truth: wd {excitation['truth_wd_rad_s']:.4f} rad/s "
            f"(identified {excitation['wd_error']:+.2%})"
        )
    lines.append(f"residual: {verification['signal']}, window {_window(verification)}")
    header = f"{'run':<10} {'delay [s]':>9} {'residual':>12} {'reduction':>10}"
    lines += [header, "-" * len(header)]
    for row in verification["rows"]:
        lines.append(
            f"{row['run']:<10} {row['delay_s']:>9.3f} {row['residual']:>12.5g} "
            f"{_share(row['reduction']):>10}"
        )
    return "\n".join(lines)


def _window(verification: Mapping[str, Any]) -> str:
    window = verification["window"]
    return (
        f"{window['offset_s']:.2f} s to {window['offset_s'] + window['length_s']:.2f} s after "
        "each move's start"
    )


def robot_markdown(summary: Mapping[str, Any], identification: Identification) -> str:
    """The Markdown report: the robot and limits, the excitation, the mode, the verification."""
    robot, excitation = summary["robot"], summary["excitation"]
    verification, commissioned = summary["verification"], summary["commissioned"]
    limits = robot["limits"]
    mode = excitation["identified"]
    lines = [
        f"# Commissioning of joint {robot['joint']}",
        "",
        f"Commands: interface `{robot['interface']}` on `{robot['command_topic']}` (joints "
        f"{', '.join(robot['joints'])}), every {robot['sample_period_s']:g} s, paced by "
        f"`{robot['state_topic']}`. Limits given: span {limits['span'][0]:g} to "
        f"{limits['span'][1]:g}, velocity {limits['max_velocity']:g}, acceleration "
        f"{limits['max_acceleration']:g}; every commanded sample was checked against them "
        "before it was sent.",
        "",
        "## Excitation and identification",
        "",
        f"One move from {excitation['from']:.4g} to {excitation['to']:.4g}, then quiet; the "
        f"free response from {excitation['end_s'] - excitation['start_s']:.3f} s after the "
        "first sample on was identified from the joint's "
        f"effort and position (bag `{excitation['bag']}`).",
        "",
        "```",
        identified_modes_table({"excitation": identification}),
        "```",
        "",
        "Commissioned, for the structural mode the effort shows largest: "
        f"{commissioned['type']} for wn {mode['wn_rad_s']:.4f} rad/s, zeta "
        f"{mode['zeta']:.4f} (wd {mode['wd_rad_s']:.4f} rad/s), in "
        f"`{commissioned['params_file']}` (a `command_shaper:` section).",
    ]
    if excitation["truth_wd_rad_s"] is not None:
        lines += [
            "",
            f"The payload truth (recorded, not used to identify) swings at wd "
            f"{excitation['truth_wd_rad_s']:.4f} rad/s: the identified wd is "
            f"{excitation['wd_error']:+.2%} off it.",
        ]
    lines += ["", *_verification_lines(verification)]
    return "\n".join(lines) + "\n"


def _verification_lines(verification: Mapping[str, Any]) -> list[str]:
    move = verification["move"]
    rows = [
        (row["run"], f"{row['delay_s']:.3f}", f"{row['residual']:.5g}", _share(row["reduction"]))
        for row in verification["rows"]
    ]
    return [
        "## Verification",
        "",
        f"After {verification['settle_s']:.1f} s of settling, the same move from "
        f"{move['from']:.4g} to {move['to']:.4g} with each shaper (each returned, shaped) and "
        f"then unshaped. Residual: the largest excursion of the {verification['signal']} from "
        f"its mean, {_window(verification)} (one window for every move; bag "
        f"`{verification['bag']}`).",
        "",
        *markdown_table(("run", "delay [s]", "residual", "reduction"), rows),
    ]
