# The command shaper in front of a six-joint arm under a JointTrajectoryController.
# Send trajectories to /command_shaper/joint_trajectory (instead of the controller's topic);
# the shaped ones go to /joint_trajectory_controller/joint_trajectory. Each joint's shaper
# takes the graph shaper's parameters (type, wn_rad_s, zeta, tolerance, order,
# extra_modes_wn_rad_s, extra_modes_zeta, si_width, si_zeta_spread); `type: none` passes
# a joint unshaped. The frequencies below are examples: measure your arm's.
command_shaper:
  ros__parameters:
    mode: realtime
    input: joint_trajectory
    controller: joint_trajectory_controller
    joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
    sample_period_s: 0.005       # a point of the shaped trajectory every 5 ms
    max_samples: 100000          # most points per shaped trajectory (8 min at 5 ms)
    state_topic: /joint_states   # where the arm is before the first trajectory
    shoulder_pan_joint: {type: zvd, wn_rad_s: 12.0, zeta: 0.03}
    shoulder_lift_joint: {type: zvd, wn_rad_s: 9.0, zeta: 0.04, extra_modes_wn_rad_s: [31.0], extra_modes_zeta: [0.02]}
    elbow_joint: {type: ei, wn_rad_s: 15.0, zeta: 0.03, tolerance: 0.05}
    wrist_1_joint: {type: zv, wn_rad_s: 40.0, zeta: 0.05}
    wrist_2_joint: {type: zv, wn_rad_s: 40.0, zeta: 0.05}
    wrist_3_joint: {type: none}
