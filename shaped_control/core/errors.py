"""One error family for the whole package: every domain error is a ShapedControlError.

Messages are sentences a user can act on: they name the input, show the bad value
and say what was expected, e.g. ``zeta=1.2 is out of range for EI: expected 0 <= zeta <= 0.3``.
Every message is one line, and a value it shows is shortened (``shown``): a user who gave
a 10 MB string learns what was wrong without getting the string back.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

#: Longest representation of a value that a message shows (longer ones are cut with "…").
SHOWN_CHARS = 60
#: Longest message (a backstop for values shown without ``shown``): the middle is cut.
MESSAGE_CHARS = 1000


def one_line(text: object) -> str:
    """``text`` with every run of whitespace (newlines too) folded to one space."""
    return " ".join(str(text).split())


def clip(text: object, limit: int = SHOWN_CHARS) -> str:
    """``text`` on one line, cut to ``limit`` characters with "…" if longer."""
    line = one_line(text)
    return line if len(line) <= limit else line[: limit - 1] + "…"


def shown(value: object, limit: int = SHOWN_CHARS) -> str:
    """``repr(value)`` on one line, cut to ``limit`` characters with "…" if longer."""
    return clip(repr(value), limit)


class ShapedControlError(Exception):
    """Base class of every error that shaped_control reports to a user.

    ``str()`` is one line of at most MESSAGE_CHARS characters, whatever the message held.
    """

    def __str__(self) -> str:
        text = one_line(super().__str__())
        if len(text) <= MESSAGE_CHARS:
            return text
        half = (MESSAGE_CHARS - 3) // 2
        return f"{text[:half]} … {text[-half:]}"


class ConfigError(ShapedControlError, ValueError):
    """A parameter or input value is invalid (wrong range, not finite, wrong shape)."""


class BagError(ShapedControlError):
    """A bag file cannot be read, or is not a shaped_control/rosbag2 MCAP file."""


def _where(context: str) -> str:
    return f" for {context}" if context else ""


def require_finite(name: str, value: float, context: str = "") -> float:
    """Return ``value`` as a float, or raise ConfigError if it is not a finite number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={shown(value)} is not a number{_where(context)}") from None
    if not math.isfinite(number):
        raise ConfigError(
            f"{name}={shown(value)} is not finite{_where(context)}: expected a finite number"
        )
    return number


def require_positive(name: str, value: float, context: str = "") -> float:
    """Return ``value`` if it is finite and > 0, else raise ConfigError."""
    number = require_finite(name, value, context)
    if number <= 0.0:
        raise ConfigError(
            f"{name}={shown(value)} is out of range{_where(context)}: expected {name} > 0"
        )
    return number


def require_non_negative(name: str, value: float, context: str = "") -> float:
    """Return ``value`` if it is finite and >= 0, else raise ConfigError."""
    number = require_finite(name, value, context)
    if number < 0.0:
        raise ConfigError(
            f"{name}={shown(value)} is out of range{_where(context)}: expected {name} >= 0"
        )
    return number


def require_range(
    name: str,
    value: float,
    low: float,
    high: float,
    *,
    context: str = "",
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``value`` if it lies in the interval [low, high] (ends open on request)."""
    number = require_finite(name, value, context)
    below = number <= low if low_open else number < low
    above = number >= high if high_open else number > high
    if below or above:
        low_op = "<" if low_open else "<="
        high_op = "<" if high_open else "<="
        raise ConfigError(
            f"{name}={shown(value)} is out of range{_where(context)}: "
            f"expected {low:g} {low_op} {name} {high_op} {high:g}"
        )
    return number


def require_choice(name: str, value: str, choices: Iterable[str], context: str = "") -> str:
    """Return ``value`` if it is one of ``choices``, else raise ConfigError listing them."""
    options = list(choices)
    if value not in options:
        raise ConfigError(
            f"{name}={shown(value)} is not a known choice{_where(context)}: expected one of "
            + ", ".join(options)
        )
    return value
