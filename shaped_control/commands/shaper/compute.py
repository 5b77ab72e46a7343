"""The design behind `shaper`: one shaper, its realisation at a sample period, the overlay's."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from shaped_control.core.discrete import discretize
from shaped_control.core.errors import ConfigError, require_range
from shaped_control.core.parameters import parameter
from shaped_control.core.scenario import require_shaper_samples
from shaped_control.core.shapers import SHAPERS, Shaper, design_shaper

DEFAULT_TOLERANCE = parameter("shaper", "tolerance").default
DEFAULT_ORDER = parameter("shaper", "order").default
DEFAULT_SI_WIDTH = parameter("shaper", "si_width").default
#: ``shaper --dt`` takes the sample periods that a node's control period may have.
PERIOD = parameter("controller", "control_period_s")


def design(name: str, wn: float, zeta: float, **options: Any) -> Shaper:
    """The shaper ``name`` for (wn, zeta) with the command's options (None: the default)."""
    tolerance = options["tolerance"]
    return design_shaper(
        name, wn, zeta,
        tolerance=DEFAULT_TOLERANCE if tolerance is None else tolerance,
        order=options["order"],
        si_width=options["si_width"], si_zeta_spread=options["si_zeta_spread"],
    )  # fmt: skip


def discrete_impulses(shaper: Shaper, dt_s: float) -> dict[str, Any]:
    """The shaper realised at the sample period ``dt_s``: amplitudes and sample delays."""
    assert PERIOD.low is not None and PERIOD.high is not None
    require_range("--dt", dt_s, PERIOD.low, PERIOD.high, low_open=PERIOD.low_open)
    require_shaper_samples(shaper, dt_s)  # the bound a node's shaper has: no huge history
    discrete = discretize(shaper, dt_s)
    return {
        "dt_s": dt_s,
        "amplitudes": discrete.amplitudes.tolist(),
        "delays": discrete.delays.tolist(),
    }


def overlay_names(types: str | None) -> list[str]:
    """The shaper types of ``--types T1,T2,...``; ConfigError naming an unknown one."""
    names = [name.strip().lower() for name in (types or "").split(",") if name.strip()]
    unknown = [name for name in names if name not in SHAPERS]
    if unknown:
        raise ConfigError(
            f"--types {types!r}: {', '.join(unknown)} is not a shaper type: expected "
            "names among " + ", ".join(SHAPERS)
        )
    return names


def overlay_shapers(
    first: Shaper | None, names: Sequence[str], wn: float, zeta: float, **options: Any
) -> list[Shaper]:
    """``first`` (if any) and a shaper of each other type of ``names``, for the overlay."""
    shapers = [] if first is None else [first]
    order = DEFAULT_ORDER if options["order"] is None else options["order"]
    for name in names:
        if first is not None and name == first.name:
            continue
        shapers.append(design(name, wn, zeta, **{**options, "order": order}))
    return shapers
