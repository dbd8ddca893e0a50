# base_controller parameters (mario_base.params.BaseParams; same names, SI units).
base_controller:
  ros__parameters:
    # steering-axis positions W1..W4 in base_link (FR, FL, RL, RR), m
    wheel_x_m: [0.188, 0.188, -0.188, -0.188]
    wheel_y_m: [-0.188, 0.188, 0.188, -0.188]
    wheel_radius_m: 0.0825
    max_wheel_rate_rad_s: 15.289084247470326   # 146 RPM (28PA51G)
    steer_limit_rad: 2.792526803190927          # ±160° (DRS-0101, ~320° range)
    max_steer_rate_rad_s: 6.308418983112033     # 0.166 s / 60°
    cmd_vel_timeout_s: 0.5
    control_rate_hz: 50.0
    singularity_avoidance: true
    singular_radius_m: 0.08
    singular_blend_fraction: 0.6   # fade the correction in over the disc's outer 60 % (0: as in the thesis)
    max_abs_linear_m_s: 5.0        # beyond: refused (stop), not desaturated
    max_abs_angular_rad_s: 20.0
    min_linear_m_s: 0.0001
    min_angular_rad_s: 0.0001
    alignment_scaling: true
    command_on_cmd_vel: true       # also step on each new /cmd_vel: 12–13 → 1 ms median latency (mario bench latency, 40 steps)
    lockstep: false                # true: one step per /cmd_vel, the timer only when it is late (drives)
    odom_var_xy_per_m: 0.0004
    odom_var_yaw_per_rad: 0.001
    odom_var_yaw_per_m: 0.001
    odom_slip_window_s: 1.0        # the trailing window of the wheels' Kabsch misfit (slip fraction)
    odom_var_slip_gain: 30.0       # the slip bound's gain (0: the constant covariance above); docs/fusion.md, *The slip covariance by default*
    odom_twist_var_linear: 0.0004
    odom_twist_var_angular: 0.0025
    odom_frame_id: odom
    base_frame_id: base_link
