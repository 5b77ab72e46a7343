# The command shaper in front of one joint under a forward_command_controller (position
# interface), e.g. a crane boom. Publish std_msgs/Float64MultiArray setpoints, one value
# per joint in the order of `joints`, to /command_shaper/commands; the shaped ones go to
# /forward_position_controller/commands every sample_period_s. For a velocity interface
# set `interface: velocity` and `controller: forward_velocity_controller`: a stale
# velocity (older than timeout_s) then becomes 0, shaped, and the joint stops.
command_shaper:
  ros__parameters:
    mode: realtime
    input: commands
    interface: position
    controller: forward_position_controller
    joints: [boom_joint]
    sample_period_s: 0.002       # the controller's update rate (500 Hz)
    timeout_s: 0.5
    boom_joint: {type: ei, wn_rad_s: 9.4, zeta: 0.02, tolerance: 0.05}
