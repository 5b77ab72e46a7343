"""Modes of the closed loop (plant and feedback together), and the shaper design for them.

A shaper acts on the reference of the closed loop, so what rings after a shaped move are
the poles of the closed loop, not those of the plant alone: the feedback shifts the hidden
mode of mass 2 and adds poles of its own (the paper's PID: a pair at about 6.6 rad/s with
zeta about 0.36, and a slow real pole of its integrator).

The model is the exact discrete-time loop at the control period, as the simulator and the
lockstep graph run it: the plant's zero-order hold over one period, the controller's own
difference equations (the PID's backward-rectangle integral and its derivative filter),
no delay between measurement and effort. Each eigenvalue z is mapped back to the s-plane
with s = log(z) / dt; a real z < 0 (a loop faster than the sample rate: it alternates sign
every sample) is reported as a real pole of rate -ln|z| / dt. The continuous-time loop
(``discrete=False``) is there for comparison; the two agree where |s| dt is small.

The loop is linear where the modes describe it: the PID while its command stays inside
the actuator limit and its integral inside its clamp (no anti-windup hold); the SMC inside
its boundary layer with SAT switching, where sat(s/Phi) = s/Phi. The SMC's gain
K = F + eta depends on |x1| (eq. 15), so it is linearised at the trajectory's target at
rest (where the residual vibration is measured); outside the boundary layer, or with SIGN
switching, the SMC is not linear and has no modes. With derivative on error or on
measurement the PID's poles are the same (the reference does not enter the loop's
matrix; only the zeros differ). Plain numpy: no ROS import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from shaped_control.core.controllers import PIDGains, SMCParams, Switching
from shaped_control.core.errors import ConfigError
from shaped_control.core.parameters import ParamValue
from shaped_control.core.plant import TwoMassParams, zoh
from shaped_control.core.scenario import Scenario
from shaped_control.core.shapers import Mode

STRUCTURAL = "structural"
LOOP = "loop"
REAL = "real"
#: The open loop's other pair: mass 1 on its ground spring, both masses nearly together.
BASE = "base"
#: A complex mode is structural (mass 2 on its spring) when x1 moves less than this
#: fraction of x2 in it; the loop's own modes move mass 1 more (the paper's PID: 0.03 in
#: its hidden mode, 0.71 in the loop's pair).
STRUCTURAL_RATIO = 0.5
#: An eigenvalue whose imaginary part is below this fraction of its modulus is real.
_REAL_TOLERANCE = 1e-12
_KIND_ORDER = {STRUCTURAL: 0, LOOP: 1, BASE: 1, REAL: 2}


@dataclass(frozen=True)
class ClosedLoopMode:
    """One pole pair (or real pole) of the closed loop and its shape on the two masses.

    ``wn_rad_s`` and ``zeta``: |s| and -Re(s)/|s| of the pole s (a real pole: its rate and
    zeta = 1). ``shape``: the eigenvector's components on x1 and x2, divided by the larger
    of the two (which is then exactly 1). ``kind``: "structural" (mostly x2 relative to
    x1), "loop" (the feedback's own), "real", or for the plant alone "base" (mass 1 on its
    ground spring). ``pole``: s in rad/s (Im >= 0); ``z``: the
    eigenvalue of the discrete-time loop (None for the continuous-time model).
    """

    wn_rad_s: float
    zeta: float
    shape: tuple[complex, complex]
    kind: str
    pole: complex
    z: complex | None = None

    @property
    def time_constant_s(self) -> float:
        """1 / (zeta wn): the time the envelope takes to fall by 1/e (s); inf if undamped.

        Negative for a mode that grows (an unstable loop): the time to grow by e.
        """
        rate = self.zeta * self.wn_rad_s
        return math.inf if rate == 0.0 else 1.0 / rate

    @property
    def deflection(self) -> float:
        """|x2 - x1| of the shape: the spring's share of the larger motion (0 to 2)."""
        return abs(self.shape[1] - self.shape[0])

    @property
    def x1_ratio(self) -> float:
        """|x1| / |x2| of the shape: how much mass 1 moves for a unit motion of mass 2."""
        return abs(self.shape[0]) / abs(self.shape[1]) if self.shape[1] else math.inf

    @property
    def alternates(self) -> bool:
        """Whether the discrete eigenvalue is a real z < 0 (the sign flips every sample)."""
        return self.z is not None and self.z.real < 0.0 and self.kind == REAL

    @property
    def shapable(self) -> Mode | None:
        """The mode as a shaper designs for it; None for a real pole (no shaper cancels it)."""
        return None if self.kind == REAL else Mode(self.wn_rad_s, self.zeta)

    def to_dict(self) -> dict[str, object]:
        """JSON layout: numbers, the shape as [re, im] pairs, the pole and z likewise."""
        pair = lambda c: [float(c.real), float(c.imag)]  # noqa: E731
        return {
            "kind": self.kind,
            "wn_rad_s": self.wn_rad_s,
            "zeta": self.zeta,
            "time_constant_s": self.time_constant_s,
            "shape_x1": pair(self.shape[0]),
            "shape_x2": pair(self.shape[1]),
            "pole": pair(self.pole),
            "z": None if self.z is None else pair(self.z),
        }


@dataclass(frozen=True)
class _LinearController:
    """A linear controller in state space: c' = F c + G y, u = H c + J y, y = (x1, v1).

    In discrete time the same letters mean c_k = F c_{k-1} + G y_k, u_k = H c_{k-1} + J y_k.
    """

    f: np.ndarray  # (n, n)
    g: np.ndarray  # (n, 2)
    h: np.ndarray  # (n,)
    j: np.ndarray  # (2,)


def _pid(gains: PIDGains, dt_s: float | None) -> _LinearController:
    """The PID with the reference at rest (e = -x1, rate = -v1); dt_s None: continuous.

    States: the integral of the error (only if ki > 0) and the filtered derivative (only if
    derivative_filter_s > 0); a state that does not reach the effort is left out.
    """
    kp, ki, kd, tf = gains.kp, gains.ki, gains.kd, gains.derivative_filter_s
    rows = []  # (f, g, h) of each state
    if dt_s is None:  # z' = -x1; tf D' = -v1 - D; u = -kp x1 + ki z + kd D
        j = [-kp, 0.0 if tf > 0.0 else -kd]
        if ki > 0.0:
            rows.append((0.0, [-1.0, 0.0], ki))
        if tf > 0.0:
            rows.append((-1.0 / tf, [0.0, -1.0 / tf], kd))
    else:  # z_k = z_{k-1} - x1_k dt; D_k = D_{k-1} + alpha (-v1_k - D_{k-1}); u_k from both
        alpha = dt_s / (tf + dt_s)
        j = [-kp - ki * dt_s, -kd * alpha]
        if ki > 0.0:
            rows.append((1.0, [-dt_s, 0.0], ki))
        if tf > 0.0:
            rows.append((1.0 - alpha, [0.0, -alpha], kd * (1.0 - alpha)))
    return _LinearController(
        f=np.diag([row[0] for row in rows]).reshape(len(rows), len(rows)),
        g=np.array([row[1] for row in rows], dtype=float).reshape(len(rows), 2),
        h=np.array([row[2] for row in rows], dtype=float),
        j=np.array(j),
    )


def smc_operating_point(scenario: Scenario) -> float:
    """Where the SMC is linearised: x1 at the trajectory's target, at rest (m)."""
    return scenario.trajectory.target_m


def _smc(params: SMCParams, target_m: float) -> _LinearController:
    """The SMC inside its boundary layer at x1 = target_m at rest (a static gain on y).

    u = u_bar - K s / Phi with s = x~' + lambda x~ and, at rest, K = dk1 |x1| + eta: the
    |v1|, |xd''| and |x~'| terms of F are zero there and multiply s, so they vanish from
    the linearisation at s = 0.
    """
    if params.switching is not Switching.SAT:
        raise ConfigError(
            "controller.smc_switching=sign is not linear anywhere (pure switching): the "
            "closed loop has no modes; use smc_switching=sat (linear inside its boundary layer)"
        )
    lam, phi = params.smc_lambda, params.boundary_layer
    gain = (params.k1_n_m.half_width * abs(target_m) + params.eta) / phi
    return _LinearController(
        f=np.zeros((0, 0)),
        g=np.zeros((0, 2)),
        h=np.zeros(0),
        j=np.array(
            [
                params.k1_n_m.nominal - gain * lam,
                params.b1_n_s_m.nominal - params.m1_kg.nominal * lam - gain,
            ]
        ),
    )


def closed_loop_matrix(scenario: Scenario, *, discrete: bool = True) -> np.ndarray:
    """The closed loop's state matrix: states x1, v1, x2, v2, then the controller's.

    ``discrete``: the one-period map of the exact discrete-time loop (else the
    continuous-time A). Raises ConfigError for a loop that is not linear (SMC with SIGN).
    """
    config, dt_s = scenario.controller, scenario.dt_s
    if isinstance(config, PIDGains):
        law = _pid(config, dt_s if discrete else None)
    else:
        law = _smc(config, smc_operating_point(scenario))
    a, b = scenario.plant.state_matrices()
    if discrete:
        a, b = zoh(a, b, dt_s)
    pick = np.zeros((2, 4))
    pick[0, 0] = pick[1, 1] = 1.0  # y = (x1, v1): what the controller measures
    top = np.hstack([a + np.outer(b, law.j @ pick), np.outer(b, law.h)])
    bottom = np.hstack([law.g @ pick, law.f])
    return np.vstack([top, bottom])


def _mode(value: complex, vector: np.ndarray, dt_s: float | None) -> ClosedLoopMode:
    """One eigenvalue (z if dt_s, else s) and its eigenvector as a ClosedLoopMode."""
    real = abs(value.imag) <= _REAL_TOLERANCE * max(abs(value), 1e-300)
    if dt_s is None:
        pole, z = complex(value.real, 0.0) if real else value, None
    else:
        z = complex(value.real, 0.0) if real else value
        modulus = max(abs(z), np.finfo(float).tiny)  # z = 0: dies within one sample
        pole = complex(math.log(modulus), 0.0 if real else math.atan2(z.imag, z.real)) / dt_s
    first, second = complex(vector[0]), complex(vector[2])
    larger = first if abs(first) >= abs(second) else second
    shape = (first / larger, second / larger)
    if real:
        rate = abs(pole.real)
        shape = (complex(shape[0].real, 0.0), complex(shape[1].real, 0.0))
        return ClosedLoopMode(rate, 1.0, shape, REAL, complex(pole.real, 0.0), z)
    wn = abs(pole)
    return ClosedLoopMode(wn, -pole.real / wn, shape, LOOP, pole, z)


def _modes(matrix: np.ndarray, dt_s: float | None, other: str = LOOP) -> list[ClosedLoopMode]:
    """The modes of ``matrix`` (one per pair or real eigenvalue), classified and sorted.

    The complex pair in which x1 moves least against x2 is structural, if its x1_ratio is
    below STRUCTURAL_RATIO; the other pairs are of kind ``other``.
    """
    values, vectors = np.linalg.eig(matrix)
    found = [
        _mode(complex(value), vectors[:, index], dt_s)
        for index, value in enumerate(values)
        if value.imag >= 0.0 or abs(value.imag) <= _REAL_TOLERANCE * abs(value)
    ]
    pairs = [mode for mode in found if mode.kind != REAL]
    hidden = min(pairs, key=lambda mode: mode.x1_ratio, default=None)
    if hidden is not None and hidden.x1_ratio >= STRUCTURAL_RATIO:
        hidden = None
    found = [
        replace(m, kind=STRUCTURAL if m is hidden else other) if m.kind != REAL else m
        for m in found
    ]
    return sorted(found, key=lambda mode: (_KIND_ORDER[mode.kind], mode.wn_rad_s))


def closed_loop_modes(scenario: Scenario, *, discrete: bool = True) -> list[ClosedLoopMode]:
    """The modes of the scenario's plant under its controller (see the module docstring).

    Sorted: the structural mode first, then the loop's own pairs, then real poles, each by
    frequency. Raises ConfigError if the loop is not linear (SMC with SIGN switching).
    """
    matrix = closed_loop_matrix(scenario, discrete=discrete)
    return _modes(matrix, scenario.dt_s if discrete else None)


def open_loop_modes(plant: TwoMassParams) -> list[ClosedLoopMode]:
    """The plant's own modes without feedback (continuous time), for comparison."""
    return _modes(plant.state_matrices()[0], None, other=BASE)


def linearisation_notes(scenario: Scenario) -> list[str]:
    """Where the modes hold, one sentence each (what is linear, where it was linearised)."""
    config = scenario.controller
    if isinstance(config, PIDGains):
        return [
            "PID: linear while the command stays within +-umax_n and the integral within "
            "its clamp (no anti-windup hold); derivative on error or on measurement give "
            "the same poles."
        ]
    target = smc_operating_point(scenario)
    notes = [
        f"SMC: linearised inside its boundary layer (sat(s/Phi) = s/Phi) at x1 = {target:g} m "
        "at rest, the trajectory's target; K = dk1 |x1| + eta there. Outside the layer the "
        "SMC is not linear and these modes do not describe it."
    ]
    offset = scenario.plant.k1_n_m - config.k1_n_m.nominal
    if offset:
        notes.append(
            f"The plant's k1 differs from k1_bar by {offset:g} N/m: at rest s is not 0, and "
            "the |v1| terms of F make the loop only piecewise linear there; the modes are "
            "those at s = 0."
        )
    return notes


def shaping_modes(modes: list[ClosedLoopMode]) -> tuple[Mode, tuple[Mode, ...]]:
    """The modes a closed-loop multi-mode shaper cancels: (structural, the loop's pairs).

    Real poles are left out: a shaper (positive impulses) cancels no real pole. Raises
    ConfigError if the loop is unstable or has no structural mode (say, the hidden mode
    overdamped).
    """
    growing = [mode for mode in modes if mode.pole.real > 0.0]
    if growing:
        raise ConfigError(
            f"the closed loop is unstable (a pole at s = {growing[0].pole.real:.4g}"
            f"{growing[0].pole.imag:+.4g}j rad/s): no shaper helps; change the gains"
        )
    hidden = [mode for mode in modes if mode.kind == STRUCTURAL]
    if not hidden:
        raise ConfigError(
            "the closed loop has no lightly damped structural mode (x2 moving against x1) "
            "to shape: see the table of `shaped-control modes`"
        )
    loop = tuple(mode.shapable for mode in modes if mode.kind == LOOP)
    return Mode(hidden[0].wn_rad_s, hidden[0].zeta), loop


#: Significant digits of a designed mode (the params file holds what was simulated).
DESIGN_DIGITS = 6


def _rounded(value: float) -> float:
    return float(f"{value:.{DESIGN_DIGITS}g}")


def shaper_design(
    modes: list[ClosedLoopMode], shaper_type: str = "zv", *, with_loop: bool = True
) -> dict[str, ParamValue]:
    """The shaper node's values that cancel the closed loop's modes (DESIGN_DIGITS digits).

    ``wn_rad_s``/``zeta``: the structural mode; ``extra_modes_*``: the loop's own pairs
    (none without ``with_loop``). Every mode is shaped with ``shaper_type``; the values
    are checked when the shaper is built (``scenario.build_shaper``).
    """
    primary, loop = shaping_modes(modes)
    extras = loop if with_loop else ()
    return {
        "type": shaper_type,
        "wn_rad_s": _rounded(primary.wn_rad_s),
        "zeta": _rounded(primary.zeta),
        "extra_modes_wn_rad_s": tuple(_rounded(mode.wn_rad_s) for mode in extras),
        "extra_modes_zeta": tuple(_rounded(mode.zeta) for mode in extras),
    }
