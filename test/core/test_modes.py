"""Closed-loop modes: the paper's numbers, checked against free responses of the simulator,
the continuous-time loop, and what a multi-mode shaper built from them buys."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from shaped_control.config import resolve_run
from shaped_control.core.errors import ConfigError
from shaped_control.core.metrics import compare_metrics
from shaped_control.core.modes import (
    BASE,
    LOOP,
    REAL,
    STRUCTURAL,
    closed_loop_modes,
    open_loop_modes,
    shaper_design,
    shaping_modes,
)
from shaped_control.core.scenario import build_shaper
from shaped_control.core.simulation import simulate, simulate_batch

CONFIG = Path(__file__).resolve().parents[2] / "config"


def scenario(name: str, **sections: dict):
    return resolve_run([CONFIG / f"{name}.yaml"], values=sections).scenario


def by_kind(modes, kind):
    return [mode for mode in modes if mode.kind == kind]


def test_paper_pid_loop_mode_and_the_shifted_hidden_mode():
    modes = closed_loop_modes(scenario("pid_zv"))

    [hidden], [loop], [real] = (by_kind(modes, k) for k in (STRUCTURAL, LOOP, REAL))
    assert loop.wn_rad_s == pytest.approx(6.6, abs=0.05)
    assert loop.zeta == pytest.approx(0.36, abs=0.005)
    # the PID shifts the hidden mode away from the plant's own (10.10 rad/s, zeta 0.051)
    [plant_hidden] = by_kind(open_loop_modes(scenario("pid_zv").plant), STRUCTURAL)
    assert plant_hidden.zeta == pytest.approx(0.0507, abs=1e-4)
    assert hidden.zeta == pytest.approx(0.0604, abs=1e-4)
    assert hidden.wn_rad_s == pytest.approx(10.100, abs=1e-3)
    # the integrator's slow real pole: no shaper cancels it
    assert real.zeta == 1.0 and real.wn_rad_s == pytest.approx(0.834, abs=1e-3)
    assert real.shapable is None
    # shapes: normalised to the larger component; the hidden mode is x2 against a still x1
    for mode in modes:
        assert max(abs(mode.shape[0]), abs(mode.shape[1])) == pytest.approx(1.0, abs=1e-15)
    assert abs(hidden.shape[0]) < 0.05 and hidden.shape[1] == 1.0
    assert 0.6 < abs(loop.shape[0]) < 0.8  # the loop's pair moves both masses


def test_open_loop_plant_modes_are_the_hidden_mode_and_mass_one_on_its_spring():
    modes = open_loop_modes(scenario("pid_zv").plant)

    assert [mode.kind for mode in modes] == [STRUCTURAL, BASE]
    assert modes[1].wn_rad_s == pytest.approx(1.038, abs=1e-3)
    assert all(mode.z is None for mode in modes)


def _free_response_misfit(result, modes) -> float:
    """Largest relative misfit of x1 and x2 by sums of the modes' z**k (and a constant)."""
    values = []
    for mode in modes:
        values += [mode.z] if mode.kind == REAL else [mode.z, np.conj(mode.z)]
    k = np.arange(len(result.t_s))
    basis = np.column_stack([np.power.outer(np.array(values), k).T, np.ones(len(k))])
    misfits = []
    for x in (result.x1, result.x2):
        coefficients, *_ = np.linalg.lstsq(basis, x.astype(complex), rcond=None)
        misfits.append(np.max(np.abs(x - (basis @ coefficients).real)) / np.ptp(x))
    return max(misfits)


@pytest.mark.parametrize(
    ("name", "offset_m", "filter_s", "tolerance"),
    [("pid_zv", 0.01, 0.0, 1e-10), ("pid_zv", 0.01, 0.02, 1e-10), ("smc_zvd", 1e-8, 0.0, 1e-3)],
    ids=["pid", "pid_derivative_filter", "smc_in_boundary_layer"],
)
def test_modes_are_those_of_the_simulated_free_response(name, offset_m, filter_s, tolerance):
    # the plant starts off the reference at rest; the simulator (controllers, plant) is
    # independent of the matrices: its free response must be a sum of the modes' z**k
    target = 1.0 if name == "smc_zvd" else 0.0  # the SMC is linearised at its target
    run = scenario(
        name,
        trajectory={"amplitude_m": 0.0, "start_m": target},
        shaper={"type": "none"},
        plant={"initial_position_m": target + offset_m},
        controller={"derivative_filter_s": filter_s},
    )
    result = simulate(run, n_steps=3000)
    modes = closed_loop_modes(run)

    assert _free_response_misfit(result, modes) < tolerance
    # a pair 1 % off in frequency does not fit: the check can fail
    shifted = [
        dataclasses.replace(m, z=m.z * np.exp(0.01j * np.angle(m.z))) if m.kind != REAL else m
        for m in modes
    ]
    assert _free_response_misfit(result, shifted) > 1e-3


def test_continuous_and_discrete_loops_agree_as_the_period_shrinks():
    errors = []
    for dt_s in (1e-3, 1e-4):
        run = scenario("pid_zv", **{"/**": {"control_period_s": dt_s}})
        exact = closed_loop_modes(run)
        continuous = closed_loop_modes(run, discrete=False)
        assert [m.kind for m in exact] == [m.kind for m in continuous]
        assert all(a.z is not None and b.z is None for a, b in zip(exact, continuous, strict=True))
        errors.append(
            max(
                max(abs(a.wn_rad_s / b.wn_rad_s - 1.0), abs(a.zeta / b.zeta - 1.0))
                for a, b in zip(exact, continuous, strict=True)
            )
        )
    assert errors[0] < 0.01  # 0.3 % at 1 ms: the sampled PID is slightly less damped
    assert errors[1] < errors[0] / 5  # first order in the period


def test_smc_fast_pole_alternates_in_discrete_time_and_the_hidden_mode_is_the_plants():
    modes = closed_loop_modes(scenario("smc_zvd"))

    [hidden] = by_kind(modes, STRUCTURAL)
    assert not by_kind(modes, LOOP)  # the SMC's own poles are real
    assert hidden.wn_rad_s == pytest.approx(10.0, abs=1e-3)  # m1 held still: sqrt(k2/m2)
    assert hidden.zeta == pytest.approx(0.05, abs=1e-4)
    # lambda = 1000 /s is faster than the 1 kHz loop can follow: z < 0
    assert any(mode.alternates for mode in modes)
    continuous = closed_loop_modes(scenario("smc_zvd"), discrete=False)
    assert max(m.wn_rad_s for m in continuous) == pytest.approx(1000.0, rel=1e-3)


def test_smc_with_sign_switching_has_no_modes():
    with pytest.raises(ConfigError, match="smc_switching=sign is not linear"):
        closed_loop_modes(scenario("smc_zvd", controller={"smc_switching": "sign"}))


def test_design_is_the_hidden_mode_plus_the_loops_pairs():
    pid = shaper_design(closed_loop_modes(scenario("pid_zv")))
    # rounded to 6 digits, so exact on any CPU: the nearest rounding boundary is 9e-9 away
    # (the loop pair's zeta, 0.3578064908), a million times what another LAPACK moves it
    assert pid["wn_rad_s"] == 10.1004 and pid["zeta"] == 0.060385
    assert pid["extra_modes_wn_rad_s"] == (6.62172,) and pid["extra_modes_zeta"] == (0.357806,)
    # the scenario file holds that design
    multimode = resolve_run([CONFIG / "pid_multimode.yaml"]).values["shaper"]
    assert {name: multimode[name] for name in pid} == pid

    smc = shaper_design(closed_loop_modes(scenario("smc_zvd")), "zvd")
    assert smc["type"] == "zvd" and smc["extra_modes_wn_rad_s"] == ()


def test_no_structural_mode_is_refused():
    modes = [m for m in closed_loop_modes(scenario("pid_zv")) if m.kind != STRUCTURAL]
    with pytest.raises(ConfigError, match="no lightly damped structural mode"):
        shaping_modes(modes)


def test_multi_mode_shaper_leaves_less_deflection_of_mass_two_than_zv_alone_with_pid():
    modes = closed_loop_modes(scenario("pid_zv"))
    designs = {
        "zv": shaper_design(modes, with_loop=False),
        "multi_mode": shaper_design(modes),
    }
    runs = [scenario("pid_zv", shaper=design) for design in designs.values()]
    results = simulate_batch(runs)
    metrics = compare_metrics({name: r.signals() for name, r in zip(designs, results, strict=True)})

    zv, multi = metrics["zv"].residual, metrics["multi_mode"].residual
    assert zv.window_s == multi.window_s  # one window: after the longer (multi-mode) shaper
    assert multi.residual_vibration < 0.2 * zv.residual_vibration
    assert zv.residual_vibration > 1e-3  # ZV alone leaves the loop's pair ringing in m2
    # what no shaper removes: the integrator's real pole keeps both masses off the target,
    # together (the spring relaxed): m2 is mm away while its deflection is a tenth of one
    assert multi.residual_deviation > 0.005
    assert multi.residual_deviation > 50 * multi.residual_vibration


def test_extra_modes_build_a_convolution_and_mismatched_lengths_are_refused():
    values = resolve_run([CONFIG / "pid_multimode.yaml"]).values["shaper"]
    shaper = build_shaper(values)
    assert shaper.name == "zv*zv" and len(shaper.modes) == 2
    assert shaper.modes[1].wn_rad_s == 6.62172

    with pytest.raises(ConfigError) as refused:
        build_shaper({**values, "extra_modes_zeta": (0.3, 0.2)})
    assert "extra_modes_wn_rad_s has 1 values" in str(refused.value)
    assert "extra_modes_zeta has 2" in str(refused.value)

    with pytest.raises(ConfigError, match=r"extra_modes_zeta\[0\]=0.357806.*zeta"):
        build_shaper({**values, "type": "ei"})  # EI holds for zeta <= 0.3 only

    passed = build_shaper({**values, "type": "none"})
    assert passed.amplitudes == (1.0,)


def test_extra_modes_are_bounded_in_number_and_range():
    with pytest.raises(ConfigError, match="has 9 values: expected at most 8"):
        resolve_run(values={"shaper": {"extra_modes_wn_rad_s": [5.0] * 9}})
    with pytest.raises(ConfigError, match=r"extra_modes_zeta=1\.5 is out of range"):
        resolve_run(values={"shaper": {"extra_modes_wn_rad_s": [5.0], "extra_modes_zeta": [1.5]}})


def test_unstable_loop_is_shown_but_not_shaped():
    modes = closed_loop_modes(scenario("pid_zv", controller={"kd": 0.0, "ki": 20000.0}))

    assert any(mode.zeta < 0.0 and mode.time_constant_s < 0.0 for mode in modes)
    [hidden] = by_kind(modes, STRUCTURAL)  # still told apart: x1 nearly still in it
    assert hidden.wn_rad_s == pytest.approx(10.0, abs=0.05) and hidden.x1_ratio < 0.05
    with pytest.raises(ConfigError, match="the closed loop is unstable"):
        shaping_modes(modes)
