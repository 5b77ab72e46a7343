"""How the reports show numbers: a few digits, scientific only where it must be."""

from __future__ import annotations

import math

import pytest

from shaped_control.commands._shared.output import legend, parameters_text
from shaped_control.core.formatting import UNDETERMINED, estimate, number


@pytest.mark.parametrize(
    ("value", "shown"),
    [
        (0.35072018935046734, "0.3507"),
        (12.566370614359172, "12.57"),
        (238.0, "238.0"),
        (3.47e15, "3.47e+15"),
        (1.5265566588595902e-16, "1.53e-16"),
        (0.0, "0"),
        (-0.0125, "-0.01250"),
        (math.nan, "-"),
        (math.inf, "inf"),
    ],
)
def test_a_number_has_four_significant_digits(value, shown):
    assert number(value) == shown


def test_an_estimate_says_when_the_data_do_not_determine_it():
    assert estimate(0.35072, 0.0) == "0.3507 ± 0"
    assert estimate(12.566, 0.0123) == "12.57 ± 0.012"
    assert estimate(0.35072, 3.47e15) == f"0.3507 {UNDETERMINED}"
    assert estimate(0.05, math.nan) == f"0.05000 {UNDETERMINED}"


def test_parameters_read_as_words_not_as_a_python_dict():
    values = {"type": "zvd", "wn_rad_s": 12.566370614359172, "extra_modes_zeta": (0.358, 0.02)}
    text = parameters_text(values)
    assert text == "type zvd, wn_rad_s 12.57, extra_modes_zeta [0.3580, 0.02000]"
    assert "{" not in text and "'" not in text


def test_a_legend_is_one_line_per_column():
    assert legend({"a": "first", "b": "second"}) == "  a: first\n  b: second"
