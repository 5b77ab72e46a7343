"""The commissioned multi-mode shaper: which type shapes the loop modes, and what it leaves.

The shaper node shapes every extra mode with the primary's type, so a type that cannot be
designed at a loop mode's damping (EI above zeta 0.3) must give way to one that can; each
band is then measured with the whole shaper at the control period.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from shaped_control.commands.commission.design import (
    band_of,
    commissioned_params_text,
    multimode_design,
)
from shaped_control.config import resolve_run
from shaped_control.core.errors import ConfigError
from shaped_control.core.identify import IdentifiedMode
from shaped_control.core.recommend import recommend_shaper, worst_vibration
from shaped_control.core.shapers import residual_vibration

CONFIG = Path(__file__).resolve().parents[2] / "config"
STRUCTURAL = IdentifiedMode(10.1, 0.06, 0.01, 0.001, "structural", 0.7, {})
LOOP = IdentifiedMode(6.62, 0.358, 0.001, 0.0005, "loop", 0.03, {})  # the PID's own pair


def shaper_of(params):
    return resolve_run(
        [CONFIG / "commissioning.yaml"], values={"shaper": dict(params)}
    ).scenario.shaper


@pytest.fixture(scope="module")
def recommendation():
    return recommend_shaper(band_of(STRUCTURAL, 0.05), 0.05, 0.001)


def only(recommendation, *types):
    """The recommendation as if its search had covered ``types`` only (the first recommended)."""
    kept = [c for c in recommendation.candidates if c.type in types]
    first = next(c for c in kept if c.type == types[0])
    return dataclasses.replace(recommendation, candidates=kept, type=first.type,
                               params=dict(first.params))  # fmt: skip


def test_the_recommended_type_shapes_the_loop_mode_when_it_can(recommendation):
    design = multimode_design(recommendation, STRUCTURAL, [LOOP], 0.05, shaper_of)
    assert design.params["type"] == recommendation.type == "si"  # SI takes zeta up to 0.5
    assert design.params["extra_modes_wn_rad_s"] == [6.62]
    assert design.params["extra_modes_zeta"] == [0.358]
    structural_s = recommendation.duration_s
    assert design.shaper.duration_s == pytest.approx(structural_s + 0.500, abs=0.01)
    (loop,) = [c for c in design.covered if c.kind == "loop"]
    assert loop.band.wn_low_rad_s == pytest.approx(6.62 * 0.95)
    # measured with the whole shaper: the loop's band within the tolerance, where the
    # structural design alone leaves a large part of the loop mode's vibration
    assert loop.worst_vibration <= 0.05
    alone = recommendation.shaper
    assert residual_vibration(alone.amplitudes, alone.times_s, 6.62, 0.358) > 0.3
    (structural,) = [c for c in design.covered if c.kind == "structural"]
    assert structural.worst_vibration <= recommendation.worst_vibration + 1e-9
    assert set(design.set_apart) == {"ei", "ei2", "ei3"}
    assert all("zeta" in why for why in design.set_apart.values())


def test_a_type_that_cannot_take_the_loop_damping_gives_way(recommendation):
    ei_first = only(recommendation, "ei", "zvd", "zvdd")
    design = multimode_design(ei_first, STRUCTURAL, [LOOP], 0.05, shaper_of)
    assert design.params["type"] == "zvd"  # the shorter of the two that can
    assert "0 <= zeta <= 0.3" in design.set_apart["ei"]
    assert worst_vibration(design.shaper, ei_first.band, 0.001) <= 0.05


def test_no_type_for_the_loop_mode_is_said(recommendation):
    with pytest.raises(ConfigError, match=r"no shaper type .* loop modes \(ei: .*zeta"):
        multimode_design(only(recommendation, "ei"), STRUCTURAL, [LOOP], 0.05, shaper_of)


def test_the_params_file_holds_the_extra_modes(tmp_path, recommendation):
    design = multimode_design(recommendation, STRUCTURAL, [LOOP], 0.05, shaper_of)
    path = tmp_path / "commissioned_shaper.yaml"
    path.write_text(commissioned_params_text(design.params, STRUCTURAL, [LOOP], "a test"))
    values = resolve_run([CONFIG / "commissioning.yaml", path]).values["shaper"]
    assert values["extra_modes_wn_rad_s"] == (6.62,) and values["extra_modes_zeta"] == (0.358,)
    assert values["wn_rad_s"] == recommendation.params["wn_rad_s"]
    assert "loop's own 6.6200 rad/s" in path.read_text()
