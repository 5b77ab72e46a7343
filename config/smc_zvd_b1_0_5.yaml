# SMC + ZVD with b1 = 0.5 N s/m, the low end of Table II: the same controller, the damping varied.
# Run: ros2 run shaped_control graph --ros-args --params-file config/smc_zvd_b1_0_5.yaml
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
    type: zvd
    wn_rad_s: 10.0  # sqrt(k2 / m2)
    zeta: 0.05  # b2 / (2 sqrt(k2 m2))

controller:
  ros__parameters:
    type: smc
    # Section V: lambda and eta of the paper; the boundary layer is not given there
    smc_lambda: 1000.0
    smc_eta: 0.001
    smc_boundary_layer: 0.01
    smc_m1_bounds_kg: [2.0, 8.0]  # Table II
    smc_k1_bounds_n_m: [1.0, 10.0]
    smc_b1_bounds_n_s_m: [0.5, 1.3]
    umax_n: 75.0

plant:
  ros__parameters:
    # Table I of the paper; b1 at the low end of Table II
    m1_kg: 5.0
    m2_kg: 0.1
    k1_n_m: 5.5
    k2_n_m: 10.0
    b1_n_s_m: 0.5
    b2_n_s_m: 0.1
    substeps: 1
    duration_s: 0.0  # 0: stop when the shaped move is over and the plant has settled
