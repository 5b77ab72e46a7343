# PID + multi-mode ZV: ZV for the closed loop's hidden mode convolved with ZV for the PID's own
# pole pair (the loop's modes: `shaped-control modes --params-file pid_zv`; the numbers below
# are its exact discrete-time closed-loop poles at 1 ms, as `--write ... --modes closed-loop` gives).
# Run: ros2 run shaped_control graph --ros-args --params-file config/pid_multimode.yaml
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
    wn_rad_s: 10.1004  # the hidden mode under the PID (open loop: 10.0, 0.05)
    zeta: 0.060385
    extra_modes_wn_rad_s: [6.62172]  # the PID's own pole pair
    extra_modes_zeta: [0.357806]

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
    duration_s: 0.0  # 0: stop when the shaped move is over and the plant has settled
