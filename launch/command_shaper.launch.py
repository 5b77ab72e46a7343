"""The command shaper in front of a ros2_control controller.

``ros2 launch shaped_control command_shaper.launch.py params_file:=FILE``: one
``command_shaper`` node reads its section of the params file (the installed
``config/robots/arm_jtc.yaml`` for a JointTrajectoryController arm by default, or
``config/robots/forward_joint.yaml`` for a forward_command_controller joint).
``mode`` is realtime (no /clock) or lockstep (paced by /clock). Remap the topics with
``--ros-args -r`` in a launch file of your own (see the README, "In front of your robot").
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = "shaped_control"

ARGUMENTS = [
    DeclareLaunchArgument(
        "params_file",
        default_value=PathJoinSubstitution(
            [FindPackageShare(PACKAGE), "config", "robots", "arm_jtc.yaml"]
        ),
        description="params file with a command_shaper section (joints, input, per-joint shapers)",
    ),
    DeclareLaunchArgument(
        "mode",
        default_value="realtime",
        choices=["lockstep", "realtime"],
        description="realtime (the node's clock) or lockstep (paced by /clock)",
    ),
]


def generate_launch_description() -> LaunchDescription:
    """The launch arguments and the command shaper."""
    shaper = Node(
        package=PACKAGE,
        executable="command_shaper",
        parameters=[LaunchConfiguration("params_file")],
        ros_arguments=["-p", ["mode:=", LaunchConfiguration("mode")]],
        output="screen",
    )
    return LaunchDescription([*ARGUMENTS, shaper])
