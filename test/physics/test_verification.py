"""The verification's metrics: one window per move at the same offset, the reduction beside the delay."""

from __future__ import annotations

import numpy as np
import pytest

from shaped_control.core.errors import ConfigError
from shaped_control.physics.verification import Window, comparison, residuals

DT_S = 0.01


def test_every_move_is_measured_over_the_same_stretch_of_its_own_free_response():
    t_s = np.arange(6000) * DT_S
    starts = {"zv": 5.0, "unshaped": 35.0}
    swing = np.where(t_s >= 35.0, 0.2, 0.01) * np.sin(3.1 * t_s)
    window = Window(2.0, 10.0)
    masks = [window.mask(t_s, start) for start in starts.values()]
    assert masks[0].sum() == masks[1].sum() == 1000
    assert t_s[masks[1]][0] == pytest.approx(37.0)
    measured = residuals(t_s, swing, starts, window)
    assert measured["zv"] == pytest.approx(0.01, rel=0.02)
    assert measured["unshaped"] == pytest.approx(0.2, rel=0.02)
    rows = comparison(measured, {"zv": 1.01})
    assert rows == [
        {"run": "zv", "delay_s": 1.01, "residual": measured["zv"],
         "reduction": pytest.approx(0.95, rel=0.01)},
        {"run": "unshaped", "delay_s": 0.0, "residual": measured["unshaped"], "reduction": 0.0},
    ]  # fmt: skip


def test_a_window_past_the_recording_is_refused_by_name():
    t_s = np.arange(100) * DT_S
    with pytest.raises(ConfigError, match="the window of the zvd move holds no recorded sample"):
        residuals(t_s, np.zeros(100), {"zvd": 5.0}, Window(1.0, 1.0))
