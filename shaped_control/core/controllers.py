"""Feedback laws for the measured mass: PID (Section IV) and sliding mode (Section V).

Both share one step interface, so the simulator and the controller node call them alike:
``step(reference, measured, dt_s)`` takes the shaped reference (position, velocity,
acceleration), the measured (x1, v1) and optionally the time since the last step, and
returns the effort on mass 1 in newtons. The effort is always finite and within +-umax_n.
A controller is built from one config, or from a sequence of B configs for a batch: then
references have shape (B, 3), measurements (B, 2) and efforts (B,).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

import numpy as np

from shaped_control.core.compiled_loop import (
    SIGNAL_LIMIT,
    Checked,
    checked,
    limited,
    pid_law,
    smc_law,
)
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
_Config = TypeVar("_Config", PIDGains, SMCParams)


def pid_law_gains(gains: PIDGains) -> tuple[float, ...]:
    """``gains`` as ``compiled_loop.pid_law`` takes them: kp, ki, kd, filter_s, bound, umax.

    The integral's bound is integral_limit_n / ki; there is none without an integral term.
    """
    ki = float(gains.ki)
    bound = float(gains.integral_limit_n) / ki if ki > 0.0 else math.inf
    umax = float(gains.umax_n)
    return float(gains.kp), ki, float(gains.kd), float(gains.derivative_filter_s), bound, umax


def smc_law_gains(params: SMCParams) -> tuple[float, ...]:
    """``params`` as ``compiled_loop.smc_law`` takes them: lambda, eta, Phi, m1, k1, b1.

    Each of m1, k1 and b1 as its nominal value, then its half-width (eq. 15).
    """
    m1, k1, b1 = params.m1_kg, params.k1_n_m, params.b1_n_s_m
    return (
        float(params.smc_lambda), float(params.eta), float(params.boundary_layer),
        m1.nominal, m1.half_width, k1.nominal, k1.half_width, b1.nominal, b1.half_width,
    )  # fmt: skip


#: One sample of a single controller: plain floats or an array, reference (3,), state (2,).
Sample = Sequence[float] | np.ndarray


class Controller(Protocol):
    """What the simulator and the controller node need from a feedback law.

    A single controller (one config) steps on plain floats and returns a float, a batch on
    arrays; both give the same numbers (the node calls the first once a step).
    """

    umax_n: float | np.ndarray
    saturated: bool | np.ndarray  # the last step clipped its command
    command: float | np.ndarray  # the last step's command before the clip (N)

    def step(
        self, reference: Sample, measured: Sample, dt_s: float | None = None
    ) -> float | np.ndarray:
        """Effort (N) for one sample of reference (.., 3) and measurement (.., 2).

        ``dt_s``: the time (s) since the last step; None is the nominal period.
        """
        ...

    def reset(self) -> None:
        """Forget the internal state (integrator, filters)."""
        ...

    def update(self, config: ControllerConfig | Sequence[ControllerConfig]) -> None:
        """Take new parameters of the same kind at runtime, without a jump in effort."""
        ...


def _batch(
    config: _Config | Sequence[_Config], kind: type[_Config], context: str
) -> tuple[_Config, int | None]:
    """The first config and the batch length (None for a single config, not a sequence).

    Every config is a validated ``kind``; a batch may differ only in numeric fields, which
    the controller stacks into arrays (``_numbers``).
    """
    if isinstance(config, kind):
        return config, None
    configs = list(config)
    if not configs:
        raise ConfigError(f"the configs of {context} are empty: expected at least one")
    first = configs[0]
    for other in configs:
        if not isinstance(other, kind):
            raise ConfigError(f"config {other!r} for {context} is not a {kind.__name__}")
        for item in dataclasses.fields(kind):
            value, expected = getattr(other, item.name), getattr(first, item.name)
            if not _is_numeric(expected) and value != expected:
                raise ConfigError(
                    f"{item.name}={value!r} differs from {expected!r} within the batch of "
                    f"{context}: a batch needs one value"
                )
    return first, len(configs)


def _same_batch(
    config: _Config | Sequence[_Config], kind: type[_Config], context: str, batch: int | None
) -> _Config:
    """The first config of ``config`` (see ``_batch``), refusing another batch length."""
    first, length = _batch(config, kind, context)
    if length != batch:
        raise ConfigError(
            f"batch={length!r} of the new configs differs from batch={batch!r} of "
            f"{context}: the batch length is fixed"
        )
    return first


def _numbers(
    config: ControllerConfig | Sequence[ControllerConfig], batch: int | None, *names: str
) -> list[float | np.ndarray]:
    """The fields ``names``: as they are for one config, as arrays (B,) for a batch."""
    if batch is None:
        return [getattr(config, name) for name in names]
    return [np.array([getattr(c, name) for c in config], dtype=float) for name in names]


def _is_numeric(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _sanitised(
    reference: np.ndarray, measured: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the inputs are sane, and the inputs with the insane samples zeroed.

    A sample is sane if every input is finite and within +-SIGNAL_LIMIT; zeroing the
    others keeps the law free of overflow (and of numpy's warnings about it). The batch
    paths use it; one controller checks its floats with ``compiled_loop.checked``.
    """
    reference, measured = np.asarray(reference, dtype=float), np.asarray(measured, dtype=float)
    with np.errstate(invalid="ignore"):  # NaN compares False: refused too
        sane = (np.abs(reference) <= SIGNAL_LIMIT).all(axis=-1)
        sane &= (np.abs(measured) <= SIGNAL_LIMIT).all(axis=-1)
    if sane.all():  # the usual case: nothing to zero
        return sane, reference, measured
    return (
        sane,
        np.where(sane[..., None], reference, 0.0),
        np.where(sane[..., None], measured, 0.0),
    )


def _checked(reference: Sample, measured: Sample) -> Checked:
    """One sample as the laws take it: floats, checked and zeroed if insane (``checked``)."""
    r0, r1, r2 = reference
    m0, m1 = measured
    return checked(float(r0), float(r1), float(r2), float(m0), float(m1))


def _limit(
    command: np.ndarray, umax_n: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The command with non-finite values zeroed, it clipped to +-umax, and where it clipped."""
    finite = np.where(np.isfinite(command), command, 0.0)
    clipped = np.clip(finite, -umax_n, umax_n)
    return finite, clipped, np.abs(finite) >= umax_n


class PIDController:
    """Discrete PID with derivative options, integral clamp and anti-windup.

    Guarded: an input that is not finite or beyond +-SIGNAL_LIMIT gives zero effort and
    leaves the integral and the derivative filter as they were, so no single bad sample
    can poison the state; the next sane sample is controlled as if it had not come.

    The integral accumulates e dt (backward rectangle) over the dt of each step, as
    control_toolbox's ``compute_command(error, dt)``: a step that comes late integrates
    the time that really passed. Anti-windup is conditional integration: while the
    command saturates in the direction the error pushes, the integral holds. The integral
    term is clamped to +-integral_limit_n as well.
    """

    def __init__(self, gains: PIDGains | Sequence[PIDGains], dt_s: float) -> None:
        self.dt_s = require_positive("dt_s", dt_s, "the PID controller")
        first, self.batch = _batch(gains, PIDGains, "the PID controller")
        self._set(gains, first)
        self.reset()

    def _set(self, gains: PIDGains | Sequence[PIDGains], first: PIDGains) -> None:
        """Keep ``gains`` and the numbers ``step`` reads (arrays (B,) for a batch)."""
        self.gains = gains
        self._derivative_on = first.derivative_on
        self._kp, self._ki, self._kd, self._filter_s, limit, self._umax_n = _numbers(
            gains, self.batch, "kp", "ki", "kd", "derivative_filter_s", "integral_limit_n", "umax_n"
        )
        if self.batch is None:  # one controller steps on plain floats, with pid_law
            self._law = pid_law_gains(gains)
            return
        self._integral_bound = np.divide(
            limit, self._ki, out=np.full(self.batch, np.inf), where=self._ki > 0.0
        )  # |integral| <= integral_limit_n / ki; no bound without an integral term

    @property
    def umax_n(self) -> float | np.ndarray:
        """Actuator limit (N)."""
        return self._umax_n

    def update(self, gains: PIDGains | Sequence[PIDGains]) -> None:
        """Change gains at runtime, keeping the integral force continuous."""
        old_ki = self._ki
        self._set(gains, _same_batch(gains, PIDGains, "the PID controller", self.batch))
        new_ki = np.asarray(self._ki, dtype=float)
        ratio = np.divide(old_ki, new_ki, out=np.ones(new_ki.shape), where=new_ki > 0.0)
        self._integral = self._integral * ratio
        if self.batch is None:
            self._integral = float(self._integral)

    def reset(self) -> None:
        """Zero the integral and the derivative filter."""
        if self.batch is None:
            self._integral = self._derivative = self.command = 0.0
            self.saturated = False
        else:
            self._integral = np.zeros(self.batch)
            self._derivative = np.zeros(self.batch)
            self.saturated = np.zeros(self.batch, dtype=bool)
            self.command = np.zeros(self.batch)  # the last law output before the clamp (N)
        self._started = False

    def step(
        self, reference: Sample, measured: Sample, dt_s: float | None = None
    ) -> float | np.ndarray:
        """Effort (N) for this sample; see the class docstring for the discrete law.

        ``dt_s`` (> 0): the time since the last step, for the integral and the derivative
        filter; None is the nominal period (lockstep and the simulator).
        """
        dt = self.dt_s if dt_s is None else dt_s
        if self.batch is None:
            return self._step_one(reference, measured, dt)
        kp, ki, kd = self._kp, self._ki, self._kd
        sane, reference, measured = _sanitised(reference, measured)
        error = reference[..., 0] - measured[..., 0]
        if self._derivative_on is DerivativeOn.ERROR:
            rate = reference[..., 1] - measured[..., 1]
        else:
            rate = -measured[..., 1]
        if self._started:
            alpha = dt / (self._filter_s + dt)
            derivative = self._derivative + alpha * (rate - self._derivative)
        else:
            derivative = rate
        bound = self._integral_bound
        integral = np.clip(self._integral + error * dt, -bound, bound)
        trial = kp * error + ki * integral + kd * derivative
        winding = (np.abs(trial) > self._umax_n) & (np.sign(trial) == np.sign(error))
        integral = np.where(winding, self._integral, integral)
        # an insane input (or a state it would make non-finite) leaves the state as it was
        keep = sane & np.isfinite(derivative) & np.isfinite(integral)
        if keep.all():  # the usual case: every sample takes its new state
            self._derivative, self._integral, self._started = derivative, integral, True
            command = kp * error + ki * integral + kd * derivative
        else:
            self._derivative = np.where(keep, derivative, self._derivative)
            self._integral = np.where(keep, integral, self._integral)
            self._started = self._started or bool(np.any(keep))
            command = kp * error + ki * self._integral + kd * self._derivative
            command = np.where(keep, command, 0.0)
        self.command, effort, self.saturated = _limit(command, self._umax_n)
        return effort

    def _step_one(self, reference: Sample, measured: Sample, dt: float) -> float:
        """``step`` of one controller in plain floats: ``compiled_loop.pid_law``."""
        command, self._integral, self._derivative, kept = pid_law(
            self._law, self._derivative_on is DerivativeOn.ERROR, dt, self._started,
            self._integral, self._derivative, _checked(reference, measured),
        )  # fmt: skip
        self._started = self._started or kept
        self.command, effort, self.saturated = limited(command, self._umax_n)
        return effort


class SMCController:
    """Sliding-mode control of the reduced-order model, exactly eqs. 9-15 of the paper.

    x~ = x1 - xd, s = x~' + lambda x~ (9-10); u = u_bar - K sat(s / Phi) (11) with
    K = F + eta (12); u_bar = k1_bar x1 + b1_bar x1' + m1_bar xd'' - m1_bar lambda x~' (14);
    F = |dk1| |x1| + |db1| |x1'| + |dm1| |xd''| + |dm1| lambda |x~'| (15), where the
    deviations are the half-widths of the Table II ranges and the barred values their
    midpoints. An input that is not finite or beyond +-SIGNAL_LIMIT gives zero effort.
    """

    def __init__(self, params: SMCParams | Sequence[SMCParams], dt_s: float) -> None:
        self.dt_s = require_positive("dt_s", dt_s, "the sliding-mode controller")
        first, self.batch = _batch(params, SMCParams, "the sliding-mode controller")
        self._set(params, first)
        self.reset()

    def _set(self, params: SMCParams | Sequence[SMCParams], first: SMCParams) -> None:
        """Keep ``params`` and the numbers ``step`` reads (arrays (B,) for a batch)."""
        self.params = params
        self._first = first  # the switching and the bounds: one for the whole batch
        self._lambda, self._eta, self._boundary_layer, self._umax_n = _numbers(
            params, self.batch, "smc_lambda", "eta", "boundary_layer", "umax_n"
        )
        if self.batch is None:  # one controller steps on plain floats, with smc_law
            self._law = smc_law_gains(params)

    @property
    def umax_n(self) -> float | np.ndarray:
        """Actuator limit (N)."""
        return self._umax_n

    def update(self, params: SMCParams | Sequence[SMCParams]) -> None:
        """Change parameters at runtime (the law is static: nothing to carry over)."""
        self._set(params, _same_batch(params, SMCParams, "the sliding-mode controller", self.batch))

    def reset(self) -> None:
        """Nothing is integrated; only the saturation flag and the last command are cleared."""
        if self.batch is None:
            self.saturated, self.command = False, 0.0
        else:
            self.saturated = np.zeros(self.batch, dtype=bool)
            self.command = np.zeros(self.batch)  # the last law output before the clamp (N)

    def step(
        self, reference: Sample, measured: Sample, dt_s: float | None = None
    ) -> float | np.ndarray:
        """Effort (N) for this sample; see the class docstring for the law.

        ``dt_s`` is taken for the common interface and not used: the law has no memory.
        """
        if self.batch is None:
            return self._step_one(reference, measured)
        p = self._first
        lam = self._lambda
        sane, reference, measured = _sanitised(reference, measured)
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
            switch = np.clip(surface / self._boundary_layer, -1.0, 1.0)
        else:
            switch = np.sign(surface)
        command = nominal - (bound + self._eta) * switch
        if not sane.all():
            command = np.where(sane, command, 0.0)
        self.command, effort, self.saturated = _limit(command, self._umax_n)
        return effort

    def _step_one(self, reference: Sample, measured: Sample) -> float:
        """``step`` of one controller in plain floats: ``compiled_loop.smc_law``."""
        saturating = self._first.switching is Switching.SAT
        command = smc_law(self._law, saturating, _checked(reference, measured))
        self.command, effort, self.saturated = limited(command, self._umax_n)
        return effort


def make_controller(
    config: ControllerConfig | Sequence[ControllerConfig], dt_s: float
) -> Controller:
    """The controller for ``config`` (or a batch of configs of one kind): PID or SMC."""
    first = config[0] if isinstance(config, Sequence) and config else config
    if isinstance(first, PIDGains):
        return PIDController(config, dt_s)
    if isinstance(first, SMCParams):
        return SMCController(config, dt_s)
    raise ConfigError(f"controller config {first!r} is neither PIDGains nor SMCParams")


__all__ = [
    "SIGNAL_LIMIT",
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
