"""The sweeps `shaped-control sweep` knows: one from ``-p`` axes, and the two ready studies.

A sweep is one or more arms; an arm is a base (params files) and its rows. Every row of
an arm is compared with its unshaped twin in the row's own residual window (see
``core.sweep``); arms are reported side by side.

- ``table2``: the paper's Table II box (m1 2-8 kg, k1 1-10 N/m, b1 0.5-1.3 N s/m), the
  whole box as a grid, for SMC + ZVD and for PID + ZV: the worst case of every metric.
- ``mismatch``: the plant's k2 and m2 each off their design values by -50 % to +50 %
  (a grid), for every shaper type designed at the nominal mode; the closed-loop reduction
  is compared with each shaper's theoretical residual vibration at the actual mode.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from shaped_control.config import resolve_run, scenario_path
from shaped_control.core.errors import require_range
from shaped_control.core.shapers import SHAPERS
from shaped_control.core.sweep import Axis, Row, grid_rows, parse_axis, random_rows

#: The ready studies and what they show.
STUDIES = {
    "table2": "SMC+ZVD and PID+ZV over the whole m1 x k1 x b1 box of Table II: worst cases",
    "mismatch": "k2 and m2 off design by up to +-50%% for every shaper: reduction against V",
}
#: Default grid points per axis of each study (sized to finish in about a minute on 2 cores).
DEFAULT_POINTS = {"table2": 4, "mismatch": 5}
#: Table II of the paper: the ranges of the observable mode.
TABLE2_BOX = {"plant.m1_kg": (2.0, 8.0), "plant.k1_n_m": (1.0, 10.0), "plant.b1_n_s_m": (0.5, 1.3)}
#: The arms of Table II: each controller with the shaper the paper pairs it with.
TABLE2_ARMS = ("smc_zvd", "pid_zv")
#: How far the mismatch study moves k2 and m2 off their design values (fraction).
MISMATCH = 0.5
MAX_POINTS = 50
#: The order of zvdn in the mismatch study (its default, 2, is zvdd again).
ZVDN_ORDER = 3


@dataclass(frozen=True)
class Arm:
    """A base and the rows swept on top of it."""

    name: str
    base_files: tuple[str, ...]
    axes: tuple[Axis, ...]
    rows: tuple[Row, ...]

    @property
    def keys(self) -> list[str]:
        """The swept parameters, in axis order."""
        return [axis.key for axis in self.axes]


def from_specs(
    name: str, base_files: Sequence[str], specs: Sequence[str], random: int | None, seed: int
) -> Arm:
    """The arm of ``-p`` axes: a grid, or ``random`` rows drawn with ``seed``."""
    axes = tuple(parse_axis(spec, random=random is not None) for spec in specs)
    rows = grid_rows(axes) if random is None else random_rows(axes, random, seed)
    return Arm(name, tuple(base_files), axes, tuple(rows))


def _points(study: str, points: int | None) -> int:
    chosen = DEFAULT_POINTS[study] if points is None else points
    require_range("--points", chosen, 2, MAX_POINTS, context=f"the {study} study")
    return int(chosen)


def table2(points: int | None) -> list[Arm]:
    """The Table II study: the whole box as a grid of ``points`` per axis, for each arm."""
    n = _points("table2", points)
    specs = [f"{key}={low!r}:{high!r}:{n}" for key, (low, high) in TABLE2_BOX.items()]
    return [from_specs(arm, [str(scenario_path(arm))], specs, None, 0) for arm in TABLE2_ARMS]


def mismatch(points: int | None, base: str | None) -> list[Arm]:
    """The mode-mismatch study on ``base`` (default pid_zv): k2 x m2 grid x every shaper.

    The shaper type is the last axis, so the rows of one plant come together and share
    their unshaped twin in a batch; zvdn runs with order ZVDN_ORDER.
    """
    n = _points("mismatch", points)
    path = str(scenario_path(base or "pid_zv"))
    plant = resolve_run([path]).values["plant"]
    specs = [
        f"{key}={plant[name] * (1 - MISMATCH)!r}:{plant[name] * (1 + MISMATCH)!r}:{n}"
        for key, name in (("plant.k2_n_m", "k2_n_m"), ("plant.m2_kg", "m2_kg"))
    ]
    shapers = ",".join(name for name in SHAPERS if name != "none")
    name = f"mismatch_{Path(path).stem}"
    order = f"shaper.order={ZVDN_ORDER}"
    return [from_specs(name, [path], [*specs, order, f"shaper.type={shapers}"], None, 0)]
