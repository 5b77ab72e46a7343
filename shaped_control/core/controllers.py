"""Feedback laws for the measured mass: PID (Section IV) and sliding mode (Section V).

Both share one step interface, so the simulator and the controller node call them alike:
``step(reference, measured)`` takes the shaped reference (position, velocity, acceleration)
and the measured (x1, v1), and returns the effort on mass 1 in newtons. The effort is
always finite and within +-umax_n. Parameters may be scalars or arrays of one batch
length B: then references have shape (B, 3), measurements (B, 2) and efforts (B,).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from shaped_control.core.errors import (
    ConfigError,
    require_non_negative,
    require_positive,
)


class DerivativeOn(enum.Enum):
    """What the PID derivative term differentiates."""

    ERROR = "error"  # kd * (r' - x1'): reacts to reference corners
    MEASUREMENT = "measurement"  # -kd * x1': no kick when the reference velocity steps


class Switching(enum.Enum):
    """The SMC discontinuous term: the boundary-layer saturation or the pure sign."""

    SAT = "sat"
    SIGN = "sign"


@dataclass(frozen=True)
class PIDGains:
    """PID gains (N/m, N/(m s), N s/m) and options; defaults are the paper's optimum."""

    kp: float = 238.0
    ki: float = 186.0
    kd: float = 28.0
    derivative_on: DerivativeOn = DerivativeOn.ERROR
    derivative_filter_s: float = 0.0
    integral_limit_n: float = 75.0
    umax_n: float = 75.0

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "derivative_filter_s", "integral_limit_n"):
            require_non_negative(name, getattr(self, name), "the PID controller")
        require_positive("umax_n", self.umax_n, "the PID controller")
        if not isinstance(self.derivative_on, DerivativeOn):
            object.__setattr__(self, "derivative_on", DerivativeOn(self.derivative_on))


@dataclass(frozen=True)
class Bounds:
    """A parameter known only within [low, high]; the midpoint is the nominal (barred) value."""

    low: float
    high: float

    @property
    def nominal(self) -> float:
        """The barred value of eq. 14: the midpoint."""
        return 0.5 * (self.low + self.high)

    @property
    def half_width(self) -> float:
        """The largest |p - p_bar| in the range, used for F in eq. 15."""
        return 0.5 * (self.high - self.low)


@dataclass(frozen=True)
class SMCParams:
    """Sliding-mode parameters: lambda (1/s), eta (N), boundary layer Phi and Table II bounds."""

    smc_lambda: float = 1000.0
    eta: float = 0.001
    boundary_layer: float = 0.01
    switching: Switching = Switching.SAT
    m1_kg: Bounds = field(default_factory=lambda: Bounds(2.0, 8.0))
    k1_n_m: Bounds = field(default_factory=lambda: Bounds(1.0, 10.0))
    b1_n_s_m: Bounds = field(default_factory=lambda: Bounds(0.5, 1.3))
    umax_n: float = 75.0

    def __post_init__(self) -> None:
        context = "the sliding-mode controller"
        require_positive("smc_lambda", self.smc_lambda, context)
        require_non_negative("eta", self.eta, context)
        require_positive("boundary_layer", self.boundary_layer, context)
        require_positive("umax_n", self.umax_n, context)
        if not isinstance(self.switching, Switching):
            object.__setattr__(self, "switching", Switching(self.switching))
        for name in ("m1_kg", "k1_n_m", "b1_n_s_m"):
            bounds = getattr(self, name)
            low = require_non_negative(f"{name} low bound", bounds.low, context)
            high = require_non_negative(f"{name} high bound", bounds.high, context)
            if high < low:
                raise ConfigError(
                    f"{name} bounds=({bounds.low!r}, {bounds.high!r}) are reversed for {context}: "
                    "expected low <= high"
                )
        if self.m1_kg.nominal <= 0.0:
            raise ConfigError(f"m1_kg bounds={self.m1_kg!r} give m1_bar <= 0 for {context}")


ControllerConfig = PIDGains | SMCParams


class Controller(Protocol):
    """What the simulator and the controller node need from a feedback law."""

    umax_n: float
    saturated: np.ndarray

    def step(self, reference: np.ndarray, measured: np.ndarray) -> np.ndarray:
        """Effort (N) for one sample of reference (.., 3) and measurement (.., 2)."""
        ...

    def reset(self) -> None:
        """Forget the internal state (integrator, filters)."""
        ...

    def update(self, config: ControllerConfig) -> None:
        """Take new parameters of the same kind at runtime, without a jump in effort."""
        ...


def _limit(command: np.ndarray, umax_n: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Clip to +-umax and replace non-finite commands by zero; also say where it clipped."""
    finite = np.where(np.isfinite(command), command, 0.0)
    clipped = np.clip(finite, -umax_n, umax_n)
    return clipped, np.abs(finite) >= umax_n


class PIDController:
    """Discrete PID with derivative options, integral clamp and anti-windup.

    The integral accumulates e dt (backward rectangle). Anti-windup is conditional
    integration: while the command saturates in the direction the error pushes, the
    integral holds. The integral term is clamped to +-integral_limit_n as well.
    """

    def __init__(self, gains: PIDGains, dt_s: float, batch: int | None = None) -> None:
        self.dt_s = require_positive("dt_s", dt_s, "the PID controller")
        self.batch = batch
        self.gains = gains
        self.reset()

    @property
    def umax_n(self) -> float:
        """Actuator limit (N)."""
        return self.gains.umax_n

    def update(self, gains: PIDGains) -> None:
        """Change gains at runtime, keeping the integral force continuous."""
        if gains.ki > 0.0:
            self._integral = self._integral * (self.gains.ki / gains.ki)
        self.gains = gains

    def reset(self) -> None:
        """Zero the integral and the derivative filter."""
        shape = () if self.batch is None else (self.batch,)
        self._integral = np.zeros(shape)
        self._derivative = np.zeros(shape)
        self._started = False
        self.saturated = np.zeros(shape, dtype=bool)

    def step(self, reference: np.ndarray, measured: np.ndarray) -> np.ndarray:
        """Effort (N) for this sample; see the class docstring for the discrete law."""
        g = self.gains
        error = reference[..., 0] - measured[..., 0]
        if g.derivative_on is DerivativeOn.ERROR:
            rate = reference[..., 1] - measured[..., 1]
        else:
            rate = -measured[..., 1]
        if self._started:
            alpha = self.dt_s / (g.derivative_filter_s + self.dt_s)
            self._derivative = self._derivative + alpha * (rate - self._derivative)
        else:
            self._derivative = rate
        self._started = True
        integral = self._integral + error * self.dt_s
        ki = np.asarray(g.ki, dtype=float)
        bound = np.divide(g.integral_limit_n, ki, out=np.full(ki.shape, np.inf), where=ki > 0.0)
        integral = np.clip(integral, -bound, bound)
        trial = g.kp * error + g.ki * integral + g.kd * self._derivative
        winding = (np.abs(trial) > g.umax_n) & (np.sign(trial) == np.sign(error))
        self._integral = np.where(winding, self._integral, integral)
        command = g.kp * error + g.ki * self._integral + g.kd * self._derivative
        effort, self.saturated = _limit(command, g.umax_n)
        return effort


class SMCController:
    """Sliding-mode control of the reduced-order model, exactly eqs. 9-15 of the paper.

    x~ = x1 - xd, s = x~' + lambda x~ (9-10); u = u_bar - K sat(s / Phi) (11) with
    K = F + eta (12); u_bar = k1_bar x1 + b1_bar x1' + m1_bar xd'' - m1_bar lambda x~' (14);
    F = |dk1| |x1| + |db1| |x1'| + |dm1| |xd''| + |dm1| lambda |x~'| (15), where the
    deviations are the half-widths of the Table II ranges and the barred values their
    midpoints.
    """

    def __init__(self, params: SMCParams, dt_s: float, batch: int | None = None) -> None:
        self.dt_s = require_positive("dt_s", dt_s, "the sliding-mode controller")
        self.batch = batch
        self.params = params
        self.reset()

    @property
    def umax_n(self) -> float:
        """Actuator limit (N)."""
        return self.params.umax_n

    def update(self, params: SMCParams) -> None:
        """Change parameters at runtime (the law is static: nothing to carry over)."""
        self.params = params

    def reset(self) -> None:
        """Nothing is integrated; only the saturation flag is cleared."""
        shape = () if self.batch is None else (self.batch,)
        self.saturated = np.zeros(shape, dtype=bool)

    def step(self, reference: np.ndarray, measured: np.ndarray) -> np.ndarray:
        """Effort (N) for this sample; see the class docstring for the law."""
        p = self.params
        lam = p.smc_lambda
        x1, v1 = measured[..., 0], measured[..., 1]
        xd_acc = reference[..., 2]
        err = x1 - reference[..., 0]
        err_rate = v1 - reference[..., 1]
        surface = err_rate + lam * err
        m1, k1, b1 = p.m1_kg, p.k1_n_m, p.b1_n_s_m
        nominal = (
            k1.nominal * x1 + b1.nominal * v1 + m1.nominal * xd_acc - m1.nominal * lam * err_rate
        )
        bound = (
            k1.half_width * np.abs(x1)
            + b1.half_width * np.abs(v1)
            + m1.half_width * np.abs(xd_acc)
            + m1.half_width * lam * np.abs(err_rate)
        )
        if p.switching is Switching.SAT:
            switch = np.clip(surface / p.boundary_layer, -1.0, 1.0)
        else:
            switch = np.sign(surface)
        effort, self.saturated = _limit(nominal - (bound + p.eta) * switch, p.umax_n)
        return effort


def make_controller(config: ControllerConfig, dt_s: float, batch: int | None = None) -> Controller:
    """The controller for ``config``: a PIDController or an SMCController."""
    if isinstance(config, PIDGains):
        return PIDController(config, dt_s, batch)
    if isinstance(config, SMCParams):
        return SMCController(config, dt_s, batch)
    raise ConfigError(f"controller config {config!r} is neither PIDGains nor SMCParams")


__all__ = [
    "Bounds",
    "Controller",
    "ControllerConfig",
    "DerivativeOn",
    "PIDController",
    "PIDGains",
    "SMCController",
    "SMCParams",
    "Switching",
    "make_controller",
]
