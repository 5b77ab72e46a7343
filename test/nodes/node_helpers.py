"""Shared pieces of the node tests: short scenarios and their offline twin."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from shaped_control.core.scenario import Scenario, load_params_file
from shaped_control.core.simulation import SimResult, simulate

#: A short ramp-wait-return (2.6 s plus the shaper), for tests that need no full run.
SHORT_TRAJECTORY = {
    "start_delay_s": 0.1,
    "ramp_s": 0.5,
    "wait_s": 1.0,
    "return_s": 0.5,
    "hold_s": 0.5,
}


def merged_sections(
    params_file: Path | None, values: Mapping[str, Mapping[str, Any]]
) -> dict[str, Any]:
    """A params-file mapping with ``values`` ({node: {name: value}}) laid over it."""
    sections = load_params_file(params_file) if params_file else {}
    for node, given in values.items():
        section = sections.setdefault(node, {}).setdefault("ros__parameters", {})
        section.update(given)
    return sections


def offline(params_file: Path | None, values: Mapping[str, Mapping[str, Any]]) -> SimResult:
    """The core's offline simulation of the same scenario."""
    return simulate(Scenario.from_params(merged_sections(params_file, values)))
