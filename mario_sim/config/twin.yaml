# Parameters of the MuJoCo twin node (mario_sim.twin_node). Units in the names.
/**:
  ros__parameters:
    world: orchard          # flat | orchard
    seed: 0                 # world, terrain, robot imperfections and sensor noise
    conditions: ideal       # ideal | field | harsh (docs/sim.md); any field of the preset
                            # can be set here by name, e.g. rut_depth_m: 0.05
    rows: 4                 # orchard: tree rows along +x, row_spacing_m apart
    row_length_m: 78.0
    row_spacing_m: 3.0
    tree_spacing_m: 2.0
    real_time_factor: 0.0   # 0 = as fast as possible (headless); 1.0 = wall time
    joint_state_rate_hz: 50.0
    imu_rate_hz: 50.0
    ground_truth_rate_hz: 50.0
    gps_rate_hz: 5.0
    clock_rate_hz: 50.0     # sim-time resolution for the other nodes' timers
    camera: "off"           # off | vga | hd720
    camera_rate_hz: 10.0
    image_encoding: mono8   # mono8 | rgb8
    image_noise_std: 2.0
    render_msaa_samples: 4  # 0 | 2 | 4 | 8: antialiasing; 0 renders ~2x faster on software GL
    camera_latency_s: 0.0   # capture to publication; > 0 renders in a worker thread (docs/sim.md)
    command_timeout_s: 0.5  # the motor controllers' own watchdog
    # IMU (eqs 4.1-4.2, 9-DOF Razor): white noise per sample, Gauss-Markov bias sigma and tau
    gyro_noise_rad_s: 0.004
    gyro_bias_rad_s: 0.002
    gyro_bias_tau_s: 300.0
    accel_noise_m_s2: 0.04
    accel_bias_m_s2: 0.02
    accel_bias_tau_s: 300.0
    attitude_noise_rad: 0.004   # AHRS roll / pitch white noise
    yaw_noise_rad: 0.006
    yaw_error_rad: 0.015        # slowly wandering heading error (magnetic disturbance)
    yaw_error_tau_s: 120.0
    # RTK GPS (Piksi) noise and the datum of the fix; gps_model: perfect (RTK everywhere) |
    # sky_view (the canopy degrades the fix: docs/fusion.md)
    gps_model: perfect
    gps_horizontal_noise_m: 0.015
    gps_vertical_noise_m: 0.03
    datum_latitude_deg: 53.3811
    datum_longitude_deg: -6.599
    datum_altitude_m: 60.0
    # lockstep: hold sim time until each command stream answered (mario drive turns it on,
    # with its own topics and leads: mario_tools.drive.lockstep_setup, docs/sim.md)
    lockstep: false
    lockstep_topics: ["/joint_commands:0.04"]   # TOPIC:LEAD_S; lead 0 = answer before /clock
    lockstep_max_wait_s: 2.0
    lockstep_max_lapses: 0     # >0: a stream lapsing more often (< 100 answers apart) stops the twin
    lockstep_resend_after_s: 1.0   # a stereo pair VO has not answered in this long is sent again (0: never)
