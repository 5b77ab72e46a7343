"""The commissioned shaper: bands of the identified modes and the multi-mode design.

The structural mode gets the recommended shaper for its band (``core.recommend``). A
lightly damped pair of the loop itself (the PID's own mode) rings after a shaped move as
well, and a shaper for the structural mode does not touch it; so each identified loop
mode is shaped too, as an extra mode (``extra_modes_wn_rad_s`` / ``extra_modes_zeta``),
convolved with the structural design. The shaper node shapes every extra mode with the
primary's type and parameters, so the type is chosen for the whole: of the types whose
best design meets the structural band, the one whose multi-mode shaper is shortest
(a type that cannot be designed at a loop mode's damping, e.g. EI above zeta 0.3, is
set apart with the reason). Each band is then measured with the whole shaper, as the
node runs it (``recommend.worst_vibration`` at the control period).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from shaped_control.config import ROS_PARAMETERS, params_file_text
from shaped_control.core.errors import ConfigError
from shaped_control.core.formatting import estimate
from shaped_control.core.identify import IdentifiedMode
from shaped_control.core.recommend import Band, Recommendation, worst_vibration
from shaped_control.core.shapers import Shaper

#: Standard errors on each side of the identified values that a band spans.
BAND_SIGMAS = 3.0


def band_of(mode: IdentifiedMode, wn_fraction: float) -> Band:
    """The band a shaper must cover for ``mode``: BAND_SIGMAS standard errors each way.

    At least ``wn_fraction`` of wn each way: the machine drifts more than the fit is unsure.
    """
    half = max(BAND_SIGMAS * mode.wn_std, wn_fraction * mode.wn_rad_s)
    zeta_half = BAND_SIGMAS * mode.zeta_std
    return Band(
        mode.wn_rad_s - half,
        mode.wn_rad_s + half,
        max(0.0, mode.zeta - zeta_half),
        min(0.99, mode.zeta + zeta_half),
    )


def band_dict(band: Band) -> dict[str, list[float]]:
    """A band as plain data (JSON): its frequency and damping ranges."""
    return {
        "wn_rad_s": [band.wn_low_rad_s, band.wn_high_rad_s],
        "zeta": [band.zeta_low, band.zeta_high],
    }


@dataclass(frozen=True)
class CoveredMode:
    """One mode the commissioned shaper is designed for, and what the shaper leaves there."""

    kind: str  # "structural" or "loop"
    mode: IdentifiedMode
    band: Band
    worst_vibration: float  # the whole shaper's worst V over the band, as the node runs it

    def to_dict(self) -> dict[str, Any]:
        """The mode, its band and the worst V there (JSON)."""
        return {
            "kind": self.kind,
            "wn_rad_s": self.mode.wn_rad_s,
            "zeta": self.mode.zeta,
            "band": band_dict(self.band),
            "worst_vibration": self.worst_vibration,
        }


@dataclass(frozen=True)
class MultiModeDesign:
    """The structural design of one type convolved with a design of that type per loop mode."""

    params: dict[str, Any]  # the shaper node's parameters (extra_modes_* set)
    shaper: Shaper
    covered: list[CoveredMode]
    set_apart: dict[str, str]  # type -> why it cannot shape the loop modes

    def to_dict(self) -> dict[str, Any]:
        """The design as plain data (JSON)."""
        return {
            "params": dict(self.params),
            "duration_s": self.shaper.duration_s,
            "modes": [covered.to_dict() for covered in self.covered],
            "types_set_apart": dict(self.set_apart),
        }


def with_loop_modes(params: Mapping[str, Any], loops: Sequence[IdentifiedMode]) -> dict[str, Any]:
    """``params`` with every loop mode as an extra mode."""
    return {
        **params,
        "extra_modes_wn_rad_s": [mode.wn_rad_s for mode in loops],
        "extra_modes_zeta": [mode.zeta for mode in loops],
    }


def multimode_design(
    recommendation: Recommendation,
    structural: IdentifiedMode,
    loops: Sequence[IdentifiedMode],
    wn_fraction: float,
    shaper_of: Callable[[Mapping[str, Any]], Shaper],
) -> MultiModeDesign:
    """The shortest multi-mode shaper for the structural band and every loop mode.

    ``shaper_of`` builds the shaper node's shaper from its parameters (it raises
    ConfigError for a design the node refuses). Raises ConfigError when no type that
    meets the structural band can shape the loop modes, saying why for each.
    """
    built: list[tuple[float, dict[str, Any], Shaper]] = []
    set_apart: dict[str, str] = {}
    for candidate in recommendation.candidates:
        if not candidate.meets:
            continue
        params = with_loop_modes(candidate.params, loops)
        try:
            shaper = shaper_of(params)
        except ConfigError as error:
            set_apart[candidate.type] = str(error)
            continue
        built.append((shaper.duration_s, params, shaper))
    if not built:
        reasons = "; ".join(f"{name}: {why}" for name, why in set_apart.items())
        raise ConfigError(
            f"no shaper type that meets the structural band can shape the loop modes ({reasons})"
        )
    _, params, shaper = min(built, key=lambda item: item[0])
    dt_s = recommendation.dt_s
    covered = [
        CoveredMode(kind, mode, band, worst_vibration(shaper, band, dt_s))
        for kind, mode, band in [
            ("structural", structural, recommendation.band),
            *[("loop", mode, band_of(mode, wn_fraction)) for mode in loops],
        ]
    ]
    return MultiModeDesign(params, shaper, covered, set_apart)


def commissioned_params_text(
    params: Mapping[str, Any],
    structural: IdentifiedMode,
    loops: Sequence[IdentifiedMode],
    source: str,
) -> str:
    """The commissioned shaper as a params file (a ``shaper:`` section)."""
    comment = [
        "Commissioned by shaped-control commission: the shaper for the identified modes,",
        f"structural {estimate(structural.wn_rad_s, structural.wn_std)} rad/s, zeta "
        f"{estimate(structural.zeta, structural.zeta_std)} (from {source})",
        *[
            f"and the loop's own {mode.wn_rad_s:.4f} rad/s, zeta {mode.zeta:.4f} (an extra mode)"
            for mode in loops
        ],
        "Use: --params-file <scenario> --params-file commissioned_shaper.yaml",
        "The values keep every digit: they rebuild the very shaper that was verified.",
    ]
    return params_file_text({"shaper": {ROS_PARAMETERS: dict(params)}}, "\n".join(comment))
