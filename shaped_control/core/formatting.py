"""How a number is shown to a person: a few significant digits, an estimate with its spread.

One rule for every report and statement (the core's identification sentences included):
scientific notation only where it must be, and no digits where the data determine none.
"""

from __future__ import annotations

import math

#: Magnitudes at or above this, and below SMALL, are shown in scientific notation.
LARGE = 1e6
SMALL = 1e-3
#: How an estimate whose standard deviation is larger than the value itself is shown.
UNDETERMINED = "± ?"


def number(value: float, digits: int = 4) -> str:
    """``value`` with ``digits`` significant digits: ``0.3507``, ``12.57``, ``3.47e+15``.

    Fixed notation from SMALL to LARGE, scientific outside; ``0`` for zero, ``-`` for NaN.
    """
    if math.isnan(value):
        return "-"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    size = abs(value)
    if size == 0.0:
        return "0"
    if size >= LARGE or size < SMALL:
        return f"{value:.{max(digits - 2, 1)}e}"
    decimals = max(digits - 1 - math.floor(math.log10(size)), 0)
    return f"{value:.{decimals}f}"


def estimate(value: float, std: float, digits: int = 4) -> str:
    """``value ± std``: ``0.3507 ± 0.0012``, ``0.3507 ± 0``; UNDETERMINED past the value.

    A standard deviation larger than the value (or not finite) says that the data do not
    determine it: its digits would mean nothing.
    """
    if not math.isfinite(std) or (value != 0.0 and std > abs(value)):
        return f"{number(value, digits)} {UNDETERMINED}"
    return f"{number(value, digits)} ± {number(std, 2)}"
