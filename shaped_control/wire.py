"""The wire contract: names and units that cross a topic or sit in a bag.

The nodes publish and subscribe by these names, the recorder and the analysis read bags by
them, and nothing else in the package spells them out. This module imports nothing, so
every layer (core, bag, nodes, the CLI) may use it.
"""

from __future__ import annotations

#: Nanoseconds per second: stamps are integer nanoseconds (sim time steps never drift).
NS_PER_S = 1_000_000_000

#: Joint names (REP 103 units): m1 is measured and actuated, m2 is the hidden mass.
M1 = "m1"
M2 = "m2"

CLOCK = "/clock"
REFERENCE_RAW = "/reference/raw"
REFERENCE_SHAPED = "/reference/shaped"
MEASURED = "/plant/measured"
TRUTH = "/plant/truth"
EFFORT = "/plant/effort"
#: The accelerometer on the tool (plant.imu_enabled): mass 2's acceleration along x.
IMU = "/plant/imu"
#: One message per step at which the controller clamped its command: the command before
#: the clamp (N), stamped with the state it answers. Empty while nothing saturates.
SATURATION = "/controller/saturation"
DIAGNOSTICS = "/diagnostics"

#: Every topic of the graph and its message type (``pkg/msg/Type``).
TOPIC_TYPES: dict[str, str] = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    REFERENCE_RAW: "trajectory_msgs/msg/JointTrajectory",
    REFERENCE_SHAPED: "trajectory_msgs/msg/JointTrajectory",
    MEASURED: "sensor_msgs/msg/JointState",
    TRUTH: "sensor_msgs/msg/JointState",
    EFFORT: "sensor_msgs/msg/JointState",
    IMU: "sensor_msgs/msg/Imu",
    SATURATION: "sensor_msgs/msg/JointState",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}

#: MCAP metadata record that holds a run's information: every loop node's parameter
#: values (JSON under ``params``), from which the analysis rebuilds the run's Scenario.
RUN_INFO = "shaped_control"
#: MCAP metadata record of the recorder itself: what it lost or could not write (the
#: last record of a bag is the recorder's final word).
RECORDER_INFO = "shaped_control.recorder"
#: Key of the run information that holds the parameter values (JSON ``{node: {name: v}}``).
RUN_INFO_PARAMS = "params"
