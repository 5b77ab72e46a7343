"""Parameters over the parameter services: declaration, runtime changes, refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from node_helpers import SHORT_TRAJECTORY, call
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import (
    DescribeParameters,
    GetParameters,
    SetParameters,
    SetParametersAtomically,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectory

from shaped_control.core.errors import ConfigError
from shaped_control.nodes.graph import Graph
from shaped_control.nodes.qos import CHAIN_QOS

pytestmark = pytest.mark.ros


class Tuner:
    """A client node calling the parameter services of the graph's nodes, as `ros2 param` does."""

    def __init__(self, graph: Graph) -> None:
        self.graph = graph
        self.node = Node("tuner", context=graph.context)
        graph.process.add(self.node)

    def set(self, node: str, **values: object) -> list[tuple[bool, str]]:
        client = self.node.create_client(SetParameters, f"/{node}/set_parameters")
        request = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        )
        response = call(self.graph, client, request)
        return [(r.successful, r.reason) for r in response.results]

    def set_atomically(self, node: str, **values: object) -> tuple[bool, str]:
        client = self.node.create_client(
            SetParametersAtomically, f"/{node}/set_parameters_atomically"
        )
        request = SetParametersAtomically.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        )
        result = call(self.graph, client, request).result
        return result.successful, result.reason

    def get(self, node: str, name: str):
        client = self.node.create_client(GetParameters, f"/{node}/get_parameters")
        return call(self.graph, client, GetParameters.Request(names=[name])).values[0]

    def describe(self, node: str, name: str):
        client = self.node.create_client(DescribeParameters, f"/{node}/describe_parameters")
        return call(self.graph, client, DescribeParameters.Request(names=[name])).descriptors[0]


@pytest.fixture
def graph():
    values = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 3.0}}
    with Graph(values=values) as graph:
        yield graph


def test_valid_change_takes_effect_and_integer_is_accepted_for_a_float(graph):
    tuner = Tuner(graph)
    assert tuner.set("controller", kp=300.0, kd=30) == [(True, ""), (True, "")]
    assert graph.controller.controller.gains.kp == 300.0
    assert graph.controller.controller.gains.kd == 30.0
    stored = tuner.get("controller", "kd")
    assert stored.type == ParameterType.PARAMETER_DOUBLE
    assert stored.double_value == 30.0
    assert tuner.describe("controller", "kd").type == ParameterType.PARAMETER_DOUBLE
    assert tuner.set_atomically("controller", kp=5, smc_m1_bounds_kg=[3, 7]) == (True, "")
    assert tuner.get("controller", "kp").double_value == 5.0
    bounds = tuner.get("controller", "smc_m1_bounds_kg")
    assert bounds.type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert list(bounds.double_array_value) == [3.0, 7.0]


def test_bad_change_is_refused_with_a_reason_naming_the_parameter(graph):
    tuner = Tuner(graph)
    [(ok, reason)] = tuner.set("shaper", zeta=1.5)
    assert not ok
    assert "zeta" in reason
    assert graph.shaper.parameters.values["zeta"] == 0.05
    assert tuner.get("shaper", "zeta").double_value == 0.05

    [(ok, reason)] = tuner.set("controller", kp="fast")
    assert not ok
    assert "controller.kp='fast' is not a number" in reason
    assert graph.controller.controller.gains.kp == 238.0

    refused = (False, "controller.kd='soft' is not a number")
    assert tuner.set_atomically("controller", kp=300.0, kd="soft") == refused
    assert tuner.get("controller", "kp").double_value == 238.0


@pytest.mark.parametrize(
    ("node", "name", "value", "reason"),
    [
        ("controller", "kp", "fast", "controller.kp='fast' is not a number"),
        ("controller", "kp", True, "controller.kp=True is not a number"),
        ("controller", "kp", math.inf, "controller.kp=inf is not finite: expected a finite number"),
        (
            "controller",
            "smc_m1_bounds_kg",
            "heavy",
            "controller.smc_m1_bounds_kg='heavy' is not a list of numbers",
        ),
        ("shaper", "type", 3, "shaper.type=3 is not a string"),
        ("shaper", "order", "3", "shaper.order='3' is not an integer"),
        ("shaper", "order", 25, "shaper.order=25 is out of range: expected order <= 20"),
        ("shaper", "zeta", 1.5, "shaper.zeta=1.5 is out of range: expected zeta <= 0.999"),
        ("shaper", "wn_rad_s", 0.0, "shaper.wn_rad_s=0.0 is out of range: expected wn_rad_s > 0"),
    ],
)
def test_refused_set_says_why_in_the_tables_words_and_changes_nothing(
    graph, node, name, value, reason
):
    tuner = Tuner(graph)
    stored = tuner.get(node, name)
    declared_type = tuner.describe(node, name).type
    assert declared_type == stored.type
    assert tuner.set(node, **{name: value}) == [(False, reason)]
    assert tuner.set_atomically(node, **{name: value}) == (False, reason)
    assert tuner.describe(node, name).type == declared_type
    assert tuner.get(node, name) == stored


def test_the_whole_set_is_validated_by_the_core(graph):
    tuner = Tuner(graph)
    # zeta=0.5 is fine for ZV but out of range for EI: the core's builder says so.
    assert tuner.set("shaper", zeta=0.5) == [(True, "")]
    [(ok, reason)] = tuner.set("shaper", type="ei")
    assert not ok
    assert "zeta=0.5 is out of range for EI" in reason
    assert graph.shaper.parameters.values["type"] == "zv"
    # Changed together (atomically), type and damping are validated as one set.
    assert tuner.set_atomically("shaper", type="ei", zeta=0.2) == (True, "")
    assert graph.shaper.parameters.values["type"] == "ei"


def test_read_only_parameter_is_refused(graph):
    tuner = Tuner(graph)
    [(ok, reason)] = tuner.set("plant", m1_kg=3.0)
    assert not ok
    assert "m1_kg" in reason
    assert graph.plant.parameters.values["m1_kg"] == 5.0


def test_descriptor_has_unit_range_and_read_only(graph):
    tuner = Tuner(graph)
    kp = tuner.describe("controller", "kp")
    assert "[N/m]" in kp.description
    assert kp.type == ParameterType.PARAMETER_DOUBLE
    assert not kp.dynamic_typing
    assert kp.floating_point_range[0].from_value == 0.0
    assert kp.additional_constraints == (
        "0 <= kp <= 1e+09; integers are accepted and stored as floats"
    )
    assert not kp.read_only
    m1 = tuner.describe("plant", "m1_kg")
    assert m1.read_only
    assert "[kg]" in m1.description
    order = tuner.describe("shaper", "order")
    assert order.integer_range[0].to_value == 20


@pytest.mark.slow
def test_shaper_change_during_a_run_does_not_make_the_reference_jump(graph):
    tuner = Tuner(graph)
    shaped: list[tuple[int, float]] = []
    tuner.node.create_subscription(
        JointTrajectory,
        "/reference/shaped",
        lambda msg: shaped.append(
            (msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, msg.points[0].positions[0])
        ),
        CHAIN_QOS,
    )
    graph.start()
    while graph.plant.time_ns < 900_000_000:  # in the middle of the ramp out
        graph.spin_once()
    assert tuner.set("shaper", type="zvd", wn_rad_s=12.0) == [(True, ""), (True, "")]
    while not graph.finished:
        graph.spin_once()
    stamps, positions = np.array(shaped).T
    assert np.all(np.diff(stamps) == 1_000_000), "one shaped sample per step, none lost"
    speed = 1.0 / SHORT_TRAJECTORY["ramp_s"]
    assert np.abs(np.diff(positions)).max() <= speed * 1e-3 * (1 + 1e-9)
    assert graph.shaper.parameters.values["type"] == "zvd"
    assert graph.shaper.streaming.shaper is graph.shaper.discrete


def test_bad_start_up_value_is_a_config_error_naming_it():
    with pytest.raises(ConfigError, match=r"shaper.zeta=2.0 is out of range"):
        Graph(values={"shaper": {"zeta": 2.0}})
