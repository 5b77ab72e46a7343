"""The sweep's spec (grid, lists, random sample), twins and worst cases."""

import pytest

from shaped_control.core.errors import ConfigError
from shaped_control.core.sweep import (
    MAX_ROWS,
    grid_rows,
    parse_axis,
    random_rows,
    twin_row,
    worst_cases,
)


def test_a_range_is_linspace_with_both_ends():
    axis = parse_axis("plant.m1_kg=2:8:7")
    assert axis.values == ("2.0", "3.0", "4.0", "5.0", "6.0", "7.0", "8.0")
    assert [float(v) for v in parse_axis("plant.b1_n_s_m=0.5:1.3:3").values] == [0.5, 0.9, 1.3]


def test_an_integer_parameter_gets_integers_and_a_list_keeps_bracketed_commas():
    assert parse_axis("plant.substeps=1:4:4").values == ("1", "2", "3", "4")
    axis = parse_axis("controller.smc_m1_bounds_kg=[2.0, 8.0],[4.0,6.0]")
    assert axis.values == ("[2.0, 8.0]", "[4.0,6.0]")
    assert parse_axis("shaper.type=zv,zvd").values == ("zv", "zvd")
    assert parse_axis("control_period_s=0.002").values == ("0.002",)


def test_a_grid_is_every_combination_last_axis_fastest():
    rows = grid_rows([parse_axis("plant.m1_kg=2:8:3"), parse_axis("controller.type=pid,smc")])
    assert rows == [
        ("plant.m1_kg=2.0", "controller.type=pid"),
        ("plant.m1_kg=2.0", "controller.type=smc"),
        ("plant.m1_kg=5.0", "controller.type=pid"),
        ("plant.m1_kg=5.0", "controller.type=smc"),
        ("plant.m1_kg=8.0", "controller.type=pid"),
        ("plant.m1_kg=8.0", "controller.type=smc"),
    ]


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ("plant.m1_kg=2:8:1", "whole number >= 2"),
        ("plant.m1_kg=2:8:2.5", "whole number >= 2"),
        ("plant.m1_kg=2:x:3", "'x' is not a number"),
        ("plant.m1_kg=8:2:3", "start <= stop"),
        ("plant.m1_kg=2:8", "start:stop:count"),
        ("plant.m1_kg=nan:8:3", "is not a number"),
        ("shaper.type=a:b:3", "not a number"),
        ("plant.m1_kg", "node.name=SPEC"),
        ("plant.m1_kg=2,,3", "empty value"),
        ("recorder.compression=zstd", "does not change a simulation"),
        (f"plant.m1_kg=2:8:{MAX_ROWS + 1}", "more than"),
    ],
)
def test_bad_specs_are_refused_naming_the_axis(spec, words):
    with pytest.raises(ConfigError, match=words) as caught:
        parse_axis(spec)
    assert spec.partition("=")[0] in str(caught.value)


def test_a_range_of_a_string_parameter_is_refused():
    with pytest.raises(ConfigError, match="list them"):
        parse_axis("controller.derivative_on=1:2:3")


def test_a_grid_too_big_or_an_axis_given_twice_is_refused():
    big = [parse_axis(f"plant.{n}=1:2:100") for n in ("m1_kg", "k1_n_m", "b1_n_s_m")]
    with pytest.raises(ConfigError, match="1000000 rows"):
        grid_rows(big)
    with pytest.raises(ConfigError, match="given twice"):
        grid_rows([parse_axis("plant.m1_kg=2"), parse_axis("plant.m1_kg=3")])


def test_random_rows_are_reproducible_and_inside_their_ranges():
    axes = [
        parse_axis("plant.m1_kg=2:8", random=True),
        parse_axis("plant.substeps=1:3", random=True),
        parse_axis("shaper.type=zv,zvd,ei", random=True),
        parse_axis("controller.kp=238", random=True),
    ]
    rows = random_rows(axes, 200, seed=7)
    assert rows == random_rows(axes, 200, seed=7)
    assert rows != random_rows(axes, 200, seed=8)
    m1 = [float(r[0].partition("=")[2]) for r in rows]
    substeps = {r[1].partition("=")[2] for r in rows}
    assert 2.0 <= min(m1) < 2.5 and 7.5 < max(m1) < 8.0
    assert substeps == {"1", "2", "3"}
    assert {r[2] for r in rows} == {"shaper.type=zv", "shaper.type=zvd", "shaper.type=ei"}
    assert {r[3] for r in rows} == {"controller.kp=238"}
    with pytest.raises(ConfigError, match="leave the count out"):
        parse_axis("plant.m1_kg=2:8:3", random=True)


def test_the_twin_replaces_the_shaper_type_by_none():
    assert twin_row(("shaper.type=zvd", "plant.m1_kg=2.0")) == (
        "plant.m1_kg=2.0",
        "shaper.type=none",
    )
    assert twin_row(("plant.m1_kg=2.0",)) == ("plant.m1_kg=2.0", "shaper.type=none")


def test_worst_cases_take_the_largest_but_the_smallest_reduction():
    records = [
        {"m1.rms_error": 0.1, "reduction": 0.9},
        {"m1.rms_error": 0.3, "reduction": None},
        {"m1.rms_error": 0.2, "reduction": 0.5},
    ]
    worst = worst_cases(records, ["m1.rms_error", "reduction", "absent"])
    assert worst == {"m1.rms_error": (0.3, 1), "reduction": (0.5, 2)}
