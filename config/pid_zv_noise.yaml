# PID + ZV shaper (Section IV) with sensor noise on mass 1 (10 um, 1 mm/s std):
# the paper's "observable in theory, not in practice" (Section I). The shaper needs no
# measurement of the mode; the feedback turns the sensor's errors into effort
# (scripts/sensor_cost.py measures how much).
# Run: ros2 run shaped_control graph --ros-args --params-file config/pid_zv_noise.yaml
/**:
  ros__parameters:
    mode: lockstep
    control_period_s: 0.001

trajectory:
  ros__parameters:
    amplitude_m: 1.0
    start_delay_s: 0.5
    ramp_s: 1.0
    wait_s: 3.0
    return_s: 1.0
    hold_s: 3.0

shaper:
  ros__parameters:
    type: zv
    wn_rad_s: 10.0  # sqrt(k2 / m2)
    zeta: 0.05  # b2 / (2 sqrt(k2 m2))

controller:
  ros__parameters:
    type: pid
    # Section IV: gains optimised on the reduced-order model (integers work for floats)
    kp: 238
    ki: 186
    kd: 28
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
    substeps: 1
    duration_s: 10.0  # fixed: a noisy loop need not settle within the 1 mm/s rule
    # the sensor of mass 1: Gaussian noise, seeded (the same run every time)
    noise_pos_m: 1.0e-5  # 10 um std on x1
    noise_vel_m_s: 1.0e-3  # 1 mm/s std on v1
    seed: 1
