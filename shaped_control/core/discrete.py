"""Discrete-time shapers: impulses on a sample grid, offline shaping and a streaming shaper.

``discretize`` moves each impulse onto the grid without losing the cancellation: an impulse
between two samples is split between them so that its vibration vector at the design mode
is kept exactly (then the amplitudes are renormalised to sum 1), so V stays 0 at the mode
and the gain stays 1 (placement ``modal``, the default). Placement ``linear`` splits it
linearly instead, keeping its sum and its time (the first moment): the continuous-time
impulse train, sampled, which leaves V a little above 0 at the mode. ``round_to_grid`` is
the naive rounding, kept for comparison.
``shape_signal`` shapes a whole signal offline; ``StreamingShaper`` does the same sample
by sample (equal to it up to floating-point rounding) and can switch shaper at runtime without a
jump. Plain numpy: no ROS import.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shaped_control.core.errors import ConfigError, require_positive
from shaped_control.core.shapers import Mode, Shaper

#: An impulse within this fraction of a sample of a grid point is taken as on the grid.
ON_GRID_FRACTION = 1e-9
#: How an impulse between two samples is split between them (parameter shaper.placement):
#: modal keeps its vibration vector at the design mode, linear its sum and its time.
PLACEMENTS = ("modal", "linear")


@dataclass(frozen=True, eq=False)
class DiscreteShaper:
    """An impulse sequence on a sample grid: amplitudes (sum 1) at integer sample delays.

    ``delays`` are int64, strictly ascending, first 0; ``dt_s`` is the sample period (s).
    Both arrays are stored read-only.
    """

    amplitudes: np.ndarray
    delays: np.ndarray
    dt_s: float

    def __post_init__(self) -> None:
        """Validate, convert to float64/int64 and freeze the arrays."""
        amplitudes = np.array(self.amplitudes, dtype=np.float64)
        delays = np.array(self.delays, dtype=np.int64)
        require_positive("dt_s", self.dt_s, "a discrete shaper")
        if amplitudes.ndim != 1 or amplitudes.shape != delays.shape or amplitudes.size == 0:
            raise ConfigError(
                f"amplitudes (shape {amplitudes.shape}) and delays (shape {delays.shape}) "
                "must be non-empty 1-D arrays of the same length for a discrete shaper"
            )
        if delays[0] != 0 or np.any(np.diff(delays) <= 0):
            raise ConfigError(
                f"delays={delays.tolist()!r} are invalid for a discrete shaper: "
                "expected strictly ascending sample delays starting at 0"
            )
        if not np.all(np.isfinite(amplitudes)) or abs(amplitudes.sum() - 1.0) > 1e-9:
            raise ConfigError(
                f"amplitudes sum to {float(amplitudes.sum())!r} for a discrete shaper: "
                "expected finite amplitudes summing to 1"
            )
        amplitudes.setflags(write=False)
        delays.setflags(write=False)
        object.__setattr__(self, "amplitudes", amplitudes)
        object.__setattr__(self, "delays", delays)
        object.__setattr__(self, "dt_s", float(self.dt_s))

    @property
    def length(self) -> int:
        """Number of samples of history the shaper needs (last delay + 1)."""
        return int(self.delays[-1]) + 1

    @property
    def duration_s(self) -> float:
        """Time of the last impulse (s)."""
        return float(self.delays[-1]) * self.dt_s

    @property
    def times_s(self) -> np.ndarray:
        """Impulse times (s)."""
        return self.delays * self.dt_s


def _accumulate(amplitudes: np.ndarray, delays: np.ndarray, dt_s: float) -> DiscreteShaper:
    """Add amplitudes that share a delay, drop exact zeros, renormalise to sum 1."""
    unique, inverse = np.unique(delays, return_inverse=True)
    summed = np.zeros(unique.size)
    np.add.at(summed, inverse, amplitudes)
    keep = (summed != 0.0) | (unique == 0)
    return DiscreteShaper(summed[keep] / summed[keep].sum(), unique[keep], dt_s)


def _grid_position(time_s: float, dt_s: float) -> tuple[int, float]:
    """Return (sample below, fraction of a sample above it); fraction 0 when on the grid."""
    position = time_s / dt_s
    nearest = round(position)
    if abs(position - nearest) <= ON_GRID_FRACTION * max(1.0, abs(position)):
        return int(nearest), 0.0
    below = math.floor(position)
    return int(below), position - below


def _require_resolvable(mode: Mode, dt_s: float) -> None:
    """Raise ConfigError unless wd * dt_s < pi, which the vibration-vector split needs."""
    if mode.wd_rad_s * dt_s >= math.pi:
        raise ConfigError(
            f"dt_s={dt_s!r} is too coarse for the mode wn_rad_s={mode.wn_rad_s:g}, "
            f"zeta={mode.zeta:g}: the split needs wd*dt_s < pi, i.e. dt_s < "
            f"{math.pi / mode.wd_rad_s:.6g} s (wd*dt_s = {mode.wd_rad_s * dt_s:.4g})"
        )


def _split_on_mode(
    amplitude: float, fraction: float, mode: Mode, dt_s: float
) -> tuple[float, float]:
    """Split one impulse between its two samples keeping its vibration vector at ``mode``.

    Solves a + b w = A u (complex, two real unknowns) with w = exp(s dt), u = exp(s tau),
    s = zeta wn + j wd and tau the offset from the lower sample.
    """
    pole = complex(mode.zeta * mode.wn_rad_s, mode.wd_rad_s)
    step = np.exp(pole * dt_s)
    target = amplitude * np.exp(pole * fraction * dt_s)
    upper = target.imag / step.imag
    return float(target.real - upper * step.real), float(upper)


def _discretize_primitive(shaper: Shaper, dt_s: float, placement: str) -> DiscreteShaper:
    """Discretize a non-convolved shaper: split on its mode, or linearly (without one)."""
    if len(shaper.modes) > 1:
        raise ConfigError(
            f"shaper {shaper.name!r} has {len(shaper.modes)} modes but no factors: "
            "build multi-mode shapers with convolve_shapers so each mode can be kept"
        )
    mode = shaper.modes[0] if shaper.modes else None
    amplitudes: list[float] = []
    delays: list[int] = []
    for amplitude, time_s in zip(shaper.amplitudes, shaper.times_s, strict=True):
        below, fraction = _grid_position(time_s, dt_s)
        if fraction == 0.0:
            amplitudes.append(amplitude)
            delays.append(below)
            continue
        if mode is None or placement == "linear":
            parts = (amplitude * (1.0 - fraction), amplitude * fraction)
        else:
            _require_resolvable(mode, dt_s)
            parts = _split_on_mode(amplitude, fraction, mode, dt_s)
        amplitudes.extend(parts)
        delays.extend((below, below + 1))
    return _accumulate(np.array(amplitudes), np.array(delays, dtype=np.int64), dt_s)


def _convolve(first: DiscreteShaper, second: DiscreteShaper) -> DiscreteShaper:
    """Convolve two discrete shapers on the same grid."""
    amplitudes = np.outer(first.amplitudes, second.amplitudes).ravel()
    delays = np.add.outer(first.delays, second.delays).ravel()
    return _accumulate(amplitudes, delays, first.dt_s)


def discretize(shaper: Shaper, dt_s: float, placement: str = "modal") -> DiscreteShaper:
    """Put ``shaper`` on the grid of period dt_s (s), keeping V = 0 at its design mode(s).

    An impulse on the grid stays; one between samples n and n+1 is split between them so
    that its vibration vector at the design mode is unchanged (``placement`` modal) or
    linearly, keeping its sum and first moment (``linear``, and for a shaper without a
    mode); then the amplitudes are renormalised to sum 1. A convolved shaper is
    discretized factor by factor and the results convolved, so every mode keeps its V.
    Raises ConfigError for an unknown placement, or if a modal split is needed and
    wd * dt_s >= pi for its mode.
    """
    step = require_positive("dt_s", dt_s, "discretize")
    if placement not in PLACEMENTS:
        raise ConfigError(
            f"placement={placement!r} is not a shaper placement: expected one of "
            + ", ".join(PLACEMENTS)
        )
    parts = [_discretize_primitive(part, step, placement) for part in (shaper.factors or (shaper,))]
    result = parts[0]
    for part in parts[1:]:
        result = _convolve(result, part)
    return result


def round_to_grid(shaper: Shaper, dt_s: float) -> DiscreteShaper:
    """Round each impulse time to the nearest sample (naive; loses V = 0). For comparison."""
    step = require_positive("dt_s", dt_s, "round_to_grid")
    delays = np.rint(np.asarray(shaper.times_s) / step).astype(np.int64)
    return _accumulate(np.asarray(shaper.amplitudes, dtype=float), delays, step)


def shape_signal(shaper: DiscreteShaper, signal: np.ndarray) -> np.ndarray:
    """Shape ``signal`` (shape (n, ...), e.g. (n, 3) pos/vel/acc) by causal convolution.

    Samples before the first are taken equal to signal[0] (the system starts at rest):
    out[k] = sum_i amplitudes[i] * signal[max(k - delays[i], 0)].
    """
    values = np.asarray(signal, dtype=float)
    if values.ndim == 0 or values.shape[0] == 0:
        raise ConfigError(f"signal of shape {values.shape} cannot be shaped: expected (n, ...)")
    history = shaper.length - 1
    padded = np.concatenate((np.repeat(values[:1], history, axis=0), values), axis=0)
    count = values.shape[0]
    shaped = np.zeros_like(values)
    for amplitude, delay in zip(shaper.amplitudes, shaper.delays, strict=True):
        start = history - int(delay)
        shaped += amplitude * padded[start : start + count]
    return shaped


class _Stage:
    """One shaper acting on one input stream: its history and its taps, in plain floats.

    A sample is a tuple of channels; the history is a ring of the last ``length`` samples,
    and tap i reads the sample ``delays[i]`` steps back (a negative index of the ring, so
    no modulo). The output sums the taps in impulse order, as ``shape_signal`` does, so
    the stream equals the offline shaping bit for bit. Plain floats: the shaper node
    steps once a sample, where numpy's per-call cost would be most of the work.
    """

    def __init__(self, shaper: DiscreteShaper, channels: int) -> None:
        self.shaper = shaper
        self.size = shaper.length
        self.taps = tuple(zip(shaper.amplitudes.tolist(), shaper.delays.tolist(), strict=True))
        self.rows: list[tuple[float, ...]] = [(0.0,) * channels] * self.size
        self.head = -1
        self.frozen: tuple[float, ...] | None = None  # input value held since a retarget
        self.frozen_steps = 0

    def fill(self, sample: tuple[float, ...]) -> None:
        """Fill the whole history with ``sample`` (rest)."""
        self.rows = [sample] * self.size

    def add(self, offset: tuple[float, ...]) -> None:
        """Add ``offset`` to every sample of the history."""
        self.rows = [_plus(row, offset) for row in self.rows]

    def push(self, sample: tuple[float, ...], out: list[float]) -> None:
        """Push one sample and add this stage's output to ``out``."""
        head = self.head = (self.head + 1) % self.size
        rows = self.rows
        rows[head] = sample
        channels = range(len(out))
        for amplitude, delay in self.taps:
            row = rows[head - delay]  # delay < size: a negative index wraps to the ring's end
            for c in channels:
                out[c] += amplitude * row[c]

    def settled(self) -> bool:
        """Whether every tap of a frozen stage sees the frozen value."""
        return self.frozen is not None and self.frozen_steps >= self.size


def _plus(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(x + y for x, y in zip(a, b, strict=True))


def _minus(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(x - y for x, y in zip(a, b, strict=True))


class StreamingShaper:
    """Causal sample-by-sample shaper, equal to ``shape_signal`` offline.

    ``step`` takes one (channels,) sample (e.g. position, velocity, acceleration) and returns
    the shaped sample as a tuple of floats; the first sample fills the history (the system
    starts at rest).

    Runtime change (``retarget``) uses incremental switching, so the output does not jump.
    A retarget takes effect at the next sample: from there the old shaper acts on the input
    frozen at that sample's value, and the new shaper acts on the increments (the input
    minus that value, zero before the switch); the output is the sum. Both shapers have
    unit gain, so the output is continuous and converges to the input. Once the old
    shaper's history holds only the frozen value, its output is that constant and it is
    folded into the new shaper's history (which then acts on the input itself). After the
    longer of the two durations the output equals the new shaper's offline output. Several
    retargets in a row stack the same way.
    By default each channel is frozen at its own value, so no channel jumps. With
    ``rates=True`` channels 1.. are the time derivatives of channel 0 (velocity,
    acceleration): they are frozen at zero instead, the derivative of a held position, so
    the shaped velocity stays the rate of the shaped position through a switch (the
    position never jumps; the velocity steps by the change in the first impulse's share).
    """

    def __init__(self, shaper: DiscreteShaper, channels: int = 3, *, rates: bool = False) -> None:
        """Create a shaper for ``channels`` input channels (no history yet)."""
        if isinstance(channels, bool) or not isinstance(channels, int) or channels < 1:
            raise ConfigError(f"channels={channels!r} is invalid: expected an int >= 1")
        self._channels = channels
        #: which channels hold their last value at a retarget (the others freeze at zero)
        self._held = (True,) + (not rates,) * (channels - 1)
        self._stages = [_Stage(shaper, channels)]
        self._base = (0.0,) * channels  # value subtracted from the input of the active stage
        self._started = False
        self._pending: DiscreteShaper | None = None  # a retarget applied at the next sample

    @property
    def shaper(self) -> DiscreteShaper:
        """The shaper the output converges to (the latest one set)."""
        return self._pending or self._stages[-1].shaper

    @property
    def switching(self) -> bool:
        """Whether an older shaper is still settling after a retarget."""
        return self._pending is not None or len(self._stages) > 1

    def step(self, sample: Sequence[float] | np.ndarray) -> tuple[float, ...]:
        """Shape one (channels,) sample and return the shaped sample."""
        shape = np.shape(sample) if isinstance(sample, np.ndarray) else (len(sample),)
        if shape != (self._channels,):
            raise ConfigError(f"sample of shape {shape} is invalid: expected ({self._channels},)")
        values = tuple(float(value) for value in sample)
        if self._pending is not None:
            self._switch(values)
        active = self._stages[-1]
        increment = _minus(values, self._base)
        if not self._started:
            active.fill(increment)
            self._started = True
        out = [0.0] * self._channels
        for stage in self._stages[:-1]:
            assert stage.frozen is not None  # every stage but the active one is frozen
            stage.push(stage.frozen, out)
            stage.frozen_steps += 1
        active.push(increment, out)
        self._fold()
        return tuple(out)

    def _fold(self) -> None:
        """Fold settled frozen stages into the active stage's history."""
        active = self._stages[-1]
        for stage in [stage for stage in self._stages[:-1] if stage.settled()]:
            assert stage.frozen is not None
            self._stages.remove(stage)
            active.add(stage.frozen)
            self._base = _minus(self._base, stage.frozen)

    def retarget(self, shaper: DiscreteShaper) -> None:
        """Switch to ``shaper`` without a jump in the output (see the class docstring)."""
        if not math.isclose(shaper.dt_s, self.shaper.dt_s, rel_tol=1e-12):
            raise ConfigError(
                f"dt_s={shaper.dt_s!r} of the new shaper differs from the stream's "
                f"dt_s={self.shaper.dt_s!r}"
            )
        if not self._started:
            self._stages = [_Stage(shaper, self._channels)]
            return
        self._pending = shaper

    def _switch(self, values: tuple[float, ...]) -> None:
        """Apply a pending retarget at this sample: freeze the old stage, start the new one."""
        old = self._stages[-1]
        held = tuple(value if hold else 0.0 for value, hold in zip(values, self._held, strict=True))
        old.frozen = _minus(held, self._base)
        self._base = held
        self._stages.append(_Stage(self._pending, self._channels))
        self._pending = None

    def reset(self) -> None:
        """Forget all history (the next sample fills it again), keeping the latest shaper."""
        self._stages = [_Stage(self.shaper, self._channels)]
        self._base = (0.0,) * self._channels
        self._started = False
        self._pending = None
