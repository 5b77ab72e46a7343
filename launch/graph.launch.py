"""The composed graph (trajectory, shaper, controller, plant in one process), from a params file.

``ros2 launch shaped_control graph.launch.py params_file:=FILE mode:=lockstep record:=true
live:=true``: the ``graph`` executable with ``--record OUTPUT_DIR`` and ``--live PORT`` as
asked. The run ends by itself (lockstep), and the launch with it: ``ros2 launch`` exits 1 if
the graph failed (a status other than 0), and a ``params_file`` that is not a file stops
the launch before anything starts (launch_ros alone would run the default scenario).
"""

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from shaped_control.launch_rules import end_launch, require_params_file

PACKAGE = "shaped_control"

ARGUMENTS = [
    DeclareLaunchArgument(
        "params_file",
        default_value=PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "pid_zv.yaml"]),
        description="ROS 2 params file of the run (a section per node and '/**')",
    ),
    DeclareLaunchArgument(
        "mode",
        default_value="lockstep",
        choices=["lockstep", "realtime"],
        description="time model of every node: lockstep (sim time, reproducible) or realtime",
    ),
    DeclareLaunchArgument(
        "record",
        default_value="false",
        choices=["true", "false"],
        description="record every topic to an MCAP bag in output_dir",
    ),
    DeclareLaunchArgument(
        "output_dir", default_value="runs", description="where record:=true writes the bag"
    ),
    DeclareLaunchArgument(
        "live",
        default_value="false",
        choices=["true", "false"],
        description="serve the topics to Foxglove over WebSocket on live_port",
    ),
    DeclareLaunchArgument(
        "live_port", default_value="8765", description="WebSocket port of live:=true"
    ),
]


def graph(context: LaunchContext) -> list[Node]:
    """The graph with the options that ``record`` and ``live`` ask for; its exit ends the launch."""
    params_file = require_params_file(LaunchConfiguration("params_file").perform(context))
    arguments = []
    if IfCondition(LaunchConfiguration("record")).evaluate(context):
        arguments += ["--record", LaunchConfiguration("output_dir")]
    if IfCondition(LaunchConfiguration("live")).evaluate(context):
        arguments += ["--live", LaunchConfiguration("live_port")]
    return [
        Node(
            package=PACKAGE,
            executable="graph",
            arguments=arguments,
            parameters=[params_file],
            ros_arguments=["-p", ["mode:=", LaunchConfiguration("mode")]],
            output="screen",
            on_exit=end_launch,
        )
    ]


def generate_launch_description() -> LaunchDescription:
    """The launch arguments, then the graph."""
    return LaunchDescription([*ARGUMENTS, OpaqueFunction(function=graph)])
