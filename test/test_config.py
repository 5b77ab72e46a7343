"""The run's configuration is read once, with ROS's YAML rules, for every entry point."""

import numpy as np
import pytest

import shaped_control.config as config
from shaped_control.config import (
    Override,
    RosArguments,
    cli_override,
    merge_sections,
    resolve_run,
    ros_override,
)
from shaped_control.core.errors import ConfigError
from shaped_control.core.parameters import resolve


@pytest.mark.parametrize(
    ("raw", "value"),
    [
        ("1e1", 10.0),
        ("1.5e-3", 0.0015),
        ("5", 5),
        ("zv", "zv"),
        ("[2.0, 8.0]", [2.0, 8.0]),
        ("true", True),
    ],
)
def test_both_override_forms_read_values_as_ros_does(raw, value):
    # `-p shaper:wn_rad_s:=1e1` (rcl) and `-p shaper.wn_rad_s=1e1` (the CLI) mean one thing
    ros, cli = ros_override(f"shaper:wn_rad_s:={raw}"), cli_override(f"shaper.wn_rad_s={raw}")
    assert ros == cli == Override("shaper", "wn_rad_s", value)
    assert type(ros.value) is type(value)


def test_an_override_without_a_node_goes_to_every_node():
    assert ros_override("mode:=realtime") == Override("/**", "mode", "realtime")
    assert cli_override("mode=realtime") == Override("/**", "mode", "realtime")
    with pytest.raises(ConfigError, match=r"is not of the form node\.name=value"):
        cli_override("kp=5")
    with pytest.raises(ConfigError, match="is not of the form name:=value"):
        ros_override("kp=5")


def test_files_merge_in_order_and_overrides_go_on_top(tmp_path):
    first, second = tmp_path / "a.yaml", tmp_path / "b.yaml"
    first.write_text("shaper:\n  ros__parameters: {type: zvd, wn_rad_s: 8.0}\n")
    second.write_text("shaper:\n  ros__parameters: {wn_rad_s: 9.0}\n")
    run = resolve_run([first, second], [ros_override("shaper:zeta:=0.1")])
    assert run.values["shaper"]["type"] == "zvd"
    assert run.values["shaper"]["wn_rad_s"] == 9.0
    assert run.values["shaper"]["zeta"] == 0.1
    assert run.scenario.shaper.name == "zvd"


def test_a_bad_value_in_a_file_names_the_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller:\n  ros__parameters: {kp: -1.0}\n")
    with pytest.raises(
        ConfigError, match=r"params file '.*bad.yaml': controller.kp=-1.0 is out of range"
    ):
        resolve_run([bad])


def test_ros_arguments_give_a_single_node_what_the_graph_gives_it(tmp_path):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(
        "/**:\n  ros__parameters: {control_period_s: 0.002}\n"
        "shaper:\n  ros__parameters: {wn_rad_s: 1e1, type: zvd}\n"
    )
    arguments = RosArguments.parse(["--params-file", str(scenario), "-p", "shaper:zeta:=2e-2"])
    given = arguments.node_values("shaper")
    assert given == {"control_period_s": 0.002, "wn_rad_s": 10.0, "type": "zvd", "zeta": 0.02}
    resolved = resolve_run([scenario], arguments.overrides).values["shaper"]
    assert {name: resolved[name] for name in given} == given


def test_merge_keeps_a_broken_section_for_resolve_to_name():
    merged = merge_sections([{"shaper": {"wn_rad_s": 5.0}}])
    with pytest.raises(ConfigError, match="section 'shaper' must hold exactly one key"):
        resolve(merged)


WRITTEN = {
    "/**": {"ros__parameters": {"mode": "lockstep", "control_period_s": 0.001}},
    "shaper": {
        "ros__parameters": {
            "type": "zvd",
            "wn_rad_s": 0.1 + 0.2,
            "zeta": 1e-06,
            "order": 3,
            "si_width": 0.5,
            "extra_modes_wn_rad_s": (6.62, 7.1),
            "extra_modes_zeta": [0.358, 0.2],
        }
    },
    "plant": {"ros__parameters": {"imu_enabled": True, "m1_kg": np.float64(5.000000000000001)}},
    "recorder": {"ros__parameters": {"run_name": "on", "output_dir": "yes", "size": 1e20}},
}


def test_the_one_params_file_writer_reads_back_to_the_same_values(tmp_path):
    path = tmp_path / "written.yaml"
    path.write_text(config.params_file_text(WRITTEN, "a comment\nof two lines"))
    assert path.read_text().startswith("# a comment\n# of two lines\n")
    back = config.load_params_file(path)
    expected = {
        node: {
            "ros__parameters": {
                name: list(value) if isinstance(value, tuple) else value
                for name, value in section["ros__parameters"].items()
            }
        }
        for node, section in WRITTEN.items()
    }
    assert back == expected  # floats to the last bit, strings that look like booleans kept
    assert type(back["plant"]["ros__parameters"]["m1_kg"]) is float
    resolved = config.resolve_run([path]).values["shaper"]
    assert resolved["extra_modes_wn_rad_s"] == (6.62, 7.1)
