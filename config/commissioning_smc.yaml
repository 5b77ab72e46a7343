# Commissioning with SMC: an excitation designed for identification (shaped-control identify BAG).
# Two short moves of 0.1 m in 0.1 s (1 m/s, the paper's speed: within the actuator limit
# and a small part of the travel), each followed by 4 s of quiet wait. Each move is a pair
# of velocity steps 0.1 s apart: it excites every mode below about 45 rad/s (its first
# spectral zero is at 2 pi / 0.1 s = 63 rad/s), and each wait records the free response
# of the closed loop (4 s: two time constants of a 10 rad/s mode with 5 % damping).
# Unshaped, so the hidden mode rings; the accelerometer on the tool is on, for comparison.
# Run: ros2 run shaped_control graph --record runs --ros-args --params-file config/commissioning_smc.yaml
/**:
  ros__parameters:
    mode: lockstep
    control_period_s: 0.001

trajectory:
  ros__parameters:
    amplitude_m: 0.1
    start_delay_s: 0.5
    ramp_s: 0.1
    wait_s: 4.0
    return_s: 0.1
    hold_s: 4.0

shaper:
  ros__parameters:
    type: none  # the mode must ring to be identified

controller:
  ros__parameters:
    type: smc
    smc_lambda: 1000.0
    smc_eta: 0.001
    smc_boundary_layer: 0.01
    umax_n: 75.0

plant:
  ros__parameters:
    # Table I of the paper
    m1_kg: 5.0
    m2_kg: 0.1
    k1_n_m: 5.5
    k2_n_m: 10.0
    b1_n_s_m: 0.9
    b2_n_s_m: 0.1
    imu_enabled: true
    imu_noise_m_s2: 0.0
    duration_s: 8.7  # the excitation's length: no settling tail
