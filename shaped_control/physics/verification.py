"""The verification of a commissioned shaper: residual vibration per move, in one window.

The verification plan (core/excitation) makes the same move unshaped and with each shaper;
each move's window starts at the same time after it (past the longest shaper's delay), so
every move is measured over the same stretch of its own free response. The vibration is
the payload's horizontal excursion from the truth where a simulator publishes one, and
otherwise the joint's effort (what a robot's own sensors show). No ROS import.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from shaped_control.core.errors import ConfigError
from shaped_control.physics.swing import residual_swing


@dataclass(frozen=True)
class Window:
    """The shared window: from ``offset_s`` after each move's start, for ``length_s``."""

    offset_s: float
    length_s: float

    def mask(self, t_s: np.ndarray, move_start_s: float) -> np.ndarray:
        """The samples of ``t_s`` in the window of the move that started at ``move_start_s``."""
        first = move_start_s + self.offset_s
        return (t_s >= first - 1e-9) & (t_s < first + self.length_s - 1e-9)


def residuals(
    t_s: np.ndarray, signal: np.ndarray, starts_s: Mapping[str, float], window: Window
) -> dict[str, float]:
    """Each move's largest excursion of ``signal`` (n, k) from its mean over its window.

    ConfigError if a window holds no sample (the recording ended early).
    """
    values = np.asarray(signal, dtype=float).reshape(len(t_s), -1)
    out = {}
    for name, start_s in starts_s.items():
        mask = window.mask(np.asarray(t_s, dtype=float), start_s)
        if not mask.any():
            raise ConfigError(f"the window of the {name} move holds no recorded sample")
        out[name] = residual_swing(values, mask)
    return out


def comparison(
    measured: Mapping[str, float], delays_s: Mapping[str, float], unshaped: str = "unshaped"
) -> list[dict[str, float | str]]:
    """One row per move: its residual, its shaper's delay and the reduction against unshaped."""
    base = measured[unshaped]
    rows: list[dict[str, float | str]] = []
    for name, residual in measured.items():
        reduction = 1.0 - residual / base if base > 0.0 else float("nan")
        rows.append(
            {
                "run": name,
                "delay_s": delays_s.get(name, 0.0),
                "residual": residual,
                "reduction": 0.0 if name == unshaped else reduction,
            }
        )
    return rows
