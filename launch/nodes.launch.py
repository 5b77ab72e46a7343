"""The four nodes as processes of their own, plus a recorder and a live server if asked.

``ros2 launch shaped_control nodes.launch.py params_file:=FILE mode:=realtime record:=true
live:=true``: ``plant``, ``controller``, ``shaper`` and ``trajectory`` each read their
section of the params file; ``recorder`` writes a bag to ``output_dir``; ``live`` serves
the topics to Foxglove on ``live_port``. In lockstep the plant ends the run by the rule of
the composed graph (``duration_s``, or with 0 when the shaped trajectory is done and the
plant has settled) and its exit ends the launch; in realtime, stop it with Ctrl-C (the bag
is finished). A process that fails ends the launch and ``ros2 launch`` exits 1; a
``params_file`` that is not a file stops the launch before anything starts.
"""

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from shaped_control.launch_rules import RUN_ARGUMENTS, end_launch, require_params_file

PACKAGE = "shaped_control"
LOOP_NODES = ("plant", "controller", "shaper", "trajectory")

DEFAULT_PARAMS = PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "pid_zv.yaml"])
ARGUMENTS = [DeclareLaunchArgument(a.name, **a.keywords(DEFAULT_PARAMS)) for a in RUN_ARGUMENTS]


def processes(context: LaunchContext) -> list[Node]:
    """The recorder and live server if asked, then the loop nodes; any exit ends the launch."""
    params_file = require_params_file(LaunchConfiguration("params_file").perform(context))
    recorder = Node(
        package=PACKAGE,
        executable="recorder",
        ros_arguments=["-p", ["output_dir:=", LaunchConfiguration("output_dir")]],
        condition=IfCondition(LaunchConfiguration("record")),
        output="screen",
        on_exit=end_launch,
    )
    live = Node(
        package=PACKAGE,
        executable="live",
        arguments=["--port", LaunchConfiguration("live_port")],
        condition=IfCondition(LaunchConfiguration("live")),
        output="screen",
        on_exit=end_launch,
    )
    loop = [
        Node(
            package=PACKAGE,
            executable=role,
            parameters=[params_file],
            ros_arguments=["-p", ["mode:=", LaunchConfiguration("mode")]],
            output="screen",
            on_exit=end_launch,
        )
        for role in LOOP_NODES
    ]
    return [recorder, live, *loop]


def generate_launch_description() -> LaunchDescription:
    """The launch arguments, then the processes."""
    return LaunchDescription([*ARGUMENTS, OpaqueFunction(function=processes)])
