"""The command shaper in front of a ros2_control controller.

``ros2 launch shaped_control command_shaper.launch.py params_file:=FILE``: one
``command_shaper`` node reads its section of the params file (the installed
``config/robots/arm_jtc.yaml`` for a JointTrajectoryController arm by default, or
``config/robots/forward_joint.yaml`` for a forward_command_controller joint).
``mode`` is realtime (no /clock) or lockstep (paced by /clock). Remap the topics with
``--ros-args -r`` in a launch file of your own (see the README, "In front of your robot").
A ``params_file`` that is not a file stops the launch before the node starts (launch_ros
alone would run the node on its defaults), and the node's exit ends the launch:
``ros2 launch`` exits 1 if it failed (a refused params file, for one).
"""

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from shaped_control.launch_rules import COMMAND_SHAPER_ARGUMENTS, end_launch, require_params_file

PACKAGE = "shaped_control"

DEFAULT_PARAMS = PathJoinSubstitution(
    [FindPackageShare(PACKAGE), "config", "robots", "arm_jtc.yaml"]
)
ARGUMENTS = [
    DeclareLaunchArgument(a.name, **a.keywords(DEFAULT_PARAMS)) for a in COMMAND_SHAPER_ARGUMENTS
]


def command_shaper(context: LaunchContext) -> list[Node]:
    """The command shaper on a params file that exists; its exit ends the launch."""
    params_file = require_params_file(LaunchConfiguration("params_file").perform(context))
    return [
        Node(
            package=PACKAGE,
            executable="command_shaper",
            parameters=[params_file],
            ros_arguments=["-p", ["mode:=", LaunchConfiguration("mode")]],
            output="screen",
            on_exit=end_launch,
        )
    ]


def generate_launch_description() -> LaunchDescription:
    """The launch arguments, then the command shaper."""
    return LaunchDescription([*ARGUMENTS, OpaqueFunction(function=command_shaper)])
