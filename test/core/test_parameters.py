import pytest

from shaped_control.core.errors import ConfigError
from shaped_control.core.parameters import NODES, PARAMETERS, node_parameters, resolve


def test_every_parameter_has_a_description_and_a_valid_default():
    for spec in PARAMETERS:
        assert spec.description.endswith(".") or spec.description.endswith(")")
        assert spec.coerce(spec.default) == spec.default


def test_defaults_are_the_paper_pid_zv_scenario():
    values = resolve({})
    assert values["controller"]["type"] == "pid"
    assert (values["controller"]["kp"], values["controller"]["kd"], values["controller"]["ki"]) == (
        238,
        28,
        186,
    )
    assert values["shaper"]["type"] == "zv"
    assert values["plant"]["m1_kg"] == 5.0


def test_integers_for_floats_are_accepted_and_wildcard_applies_to_all():
    values = resolve(
        {
            "/**": {"ros__parameters": {"control_period_s": 0.002}},
            "controller": {"ros__parameters": {"kp": 5}},
        }
    )
    assert values["controller"]["kp"] == 5.0
    assert isinstance(values["controller"]["kp"], float)
    assert all(values[node]["control_period_s"] == 0.002 for node in NODES)


@pytest.mark.parametrize(
    ("sections", "message"),
    [
        (
            {"controller": {"ros__parameters": {"kp": "fast"}}},
            r"controller.kp='fast' is not a number",
        ),
        (
            {"controller": {"ros__parameters": {"kpp": 1.0}}},
            r"controller.kpp is not a parameter of controller",
        ),
        ({"shaper": {"ros__parameters": {"zeta": 1.5}}}, r"shaper.zeta=1.5 is out of range"),
        (
            {"shaper": {"ros__parameters": {"type": "zz"}}},
            r"shaper.type='zz' is not a known choice",
        ),
        (
            {"plant": {"ros__parameters": {"substeps": 1.5}}},
            r"plant.substeps=1.5 is not an integer",
        ),
        ({"plnt": {}}, r"section 'plnt' is not a node of the graph: .*; did you mean plant\?"),
        ({"plant": {"ros__parameters": {"m1_kg": float("nan")}}}, r"plant.m1_kg=nan is not finite"),
        (
            {"controller": {"ros__parameters": {"smc_m1_bounds_kg": [2.0]}}},
            r"has 1 values: expected 2",
        ),
    ],
)
def test_bad_values_name_node_and_parameter(sections, message):
    with pytest.raises(ConfigError, match=message):
        resolve(sections)


def test_node_parameters_rejects_unknown_node():
    with pytest.raises(ConfigError, match=r"node='recorder' is not a node of the graph"):
        node_parameters("recorder")


@pytest.mark.parametrize(
    ("sections", "message"),
    [
        (
            {"controller": {"ros_parameters": {"type": "smc"}}},
            r"section 'controller' must hold exactly one key, 'ros__parameters' \(found: ros_parameters\)",
        ),
        ({"controller": {"type": "smc"}}, r"section 'controller' must hold exactly one key"),
        (
            {"shaper": {"ros__parameters": {"control_period_s": 0.0005}}},
            r"control_period_s differs between nodes \(.*shaper=0.0005.*\): .* set it once, in the '/\*\*' section",
        ),
        ({"plant": {"ros__parameters": {"mode": "realtime"}}}, r"mode differs between nodes"),
    ],
)
def test_a_file_that_would_run_another_scenario_is_refused(sections, message):
    with pytest.raises(ConfigError, match=message):
        resolve(sections)


def test_a_recorder_section_may_stand_beside_the_nodes():
    assert resolve({"recorder": {"ros__parameters": {"output_dir": "x"}}})["plant"]["m1_kg"] == 5.0


def test_yaml_numbers_are_read_as_ros_reads_them(tmp_path):
    from shaped_control.config import load_params_file

    path = tmp_path / "s.yaml"
    path.write_text("shaper:\n  ros__parameters:\n    wn_rad_s: 1e1\n    zeta: 5.0e-2\n")
    values = resolve(load_params_file(path))["shaper"]
    assert values["wn_rad_s"] == 10.0
    assert values["zeta"] == 0.05


def test_tolerance_range_is_the_widest_of_the_registry():
    from shaped_control.core.shapers import SHAPERS

    widest = max(s.tolerance_range.high for s in SHAPERS.values() if s.tolerance_range)
    spec = next(p for p in PARAMETERS if p.node == "shaper" and p.name == "tolerance")
    assert spec.high == widest


def test_the_shaper_rows_of_the_table_come_from_the_registry():
    from shaped_control.core.parameters import node_parameters
    from shaped_control.core.shapers import SHAPERS

    specs = {spec.name: spec for spec in node_parameters("shaper")}
    assert specs["type"].choices == tuple(SHAPERS)
    tolerances = [s.tolerance_range for s in SHAPERS.values() if s.tolerance_range]
    assert specs["tolerance"].low == min(r.low for r in tolerances)
    assert specs["tolerance"].high == max(r.high for r in tolerances)
    assert (specs["order"].low, specs["order"].high) == (
        SHAPERS["zvdn"].order_range.low,
        SHAPERS["zvdn"].order_range.high,
    )
