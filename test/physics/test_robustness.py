"""The crane's robustness grid: each shaper designed once, run on cranes it was not designed for."""

from __future__ import annotations

import pytest

from shaped_control.physics.robustness import crane_robustness

pytestmark = pytest.mark.slow  # six 11 s crane runs

WN_1M, ZETA = 3.112, 0.0087  # commissioned at 1 m, 5 kg (test/nodes/test_mujoco_crane.py)


def test_zv_is_exact_at_its_design_point_and_ei_holds_when_the_cable_is_longer():
    grid = crane_robustness(
        WN_1M, ZETA, masses_kg=[5.0], lengths_m=[1.0, 1.5], shapers=("zv", "ei")
    )
    zv, ei = grid.ratios["zv"][0], grid.ratios["ei"][0]
    assert zv[0] < 0.02  # designed here: 0.2 % measured
    assert zv[1] > 0.2  # 1.5 m swings 18 % slower: 29 % left
    assert ei[1] < 0.06 < zv[1]  # EI tolerates it: 3.3 % left
    assert grid.unshaped_m[0, 1] > grid.unshaped_m[0, 0] > 0.3
    lines = grid.table().splitlines()
    assert len(lines) == 4 and lines[0].startswith("| payload (kg) | cable (m)")
