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

from shaped_control.launch_rules import RUN_ARGUMENTS, end_launch, require_params_file

PACKAGE = "shaped_control"

DEFAULT_PARAMS = PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "pid_zv.yaml"])
ARGUMENTS = [DeclareLaunchArgument(a.name, **a.keywords(DEFAULT_PARAMS)) for a in RUN_ARGUMENTS]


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
