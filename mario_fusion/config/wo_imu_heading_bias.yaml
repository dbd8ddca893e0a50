# WO + IMU (wo_imu.yaml) with the heading filter's bias states (heading_bias, a MARIO extension;
# docs/fusion.md, *A heading filter with bias states*). Opt-in: `mario drive --fusion
# wo_imu_heading_bias`. Measured better than wo_imu.yaml on the orchard loops, worse on the
# flat field and on one long field loop, so it is not the default.
# mario_fusion ekf_filter_node parameters (robot_localization names; see docs/fusion.md).
/**:
  ros__parameters:
    use_sim_time: true
    frequency: 30.0
    sensor_timeout: 0.1
    map_frame: map
    odom_frame: odom
    base_link_frame: base_link
    world_frame: odom
    publish_tf: false           # tf2 is not available here; the estimate is on the topic
    print_diagnostics: true
    smooth_lagged_data: true    # VO stamps lag (image stamp + processing): re-filter them
    history_length: 1.0
    # The IMU mount in the twin / on the robot: imu_link at (-0.16, -0.05, 0.51) from base_link,
    # axes aligned (x y z roll pitch yaw; tf2 is not available, so the transform is a parameter).
    static_transforms:
      imu_link: [-0.16, -0.05, 0.51, 0.0, 0.0, 0.0]
    two_d_mode: true
    # WO's twist (vx, vy, vyaw in base_link): the motion in the robot frame even when WO's own
    # heading has drifted (the thesis: "the rotational estimation of WO has failed"), and the
    # filter re-integrates it with the IMU's yaw. Fused as absolute x, y the WO drift would
    # pass straight through and the IMU yaw could not correct it. The yaw rate too: in the
    # twin the wheels' heading is better than the AHRS's over a drive (docs/fusion.md, *Never
    # worse than the best source*). Until 25 Dec the pose was differenced (odom0_differential),
    # the same motion; but robot_localization states a differenced pose's variance as the sum
    # of the two absolute pose covariances, which grow without bound, and with the base's slip
    # covariance (on since then) the wheels' velocity was starved (docs/fusion.md, *The slip
    # covariance by default*). The twist's covariance is the step's own.
    odom0: /wheel/odom
    odom0_config: [false, false, false,  false, false, false,
                  true, true, false,  false, false, true,  false, false, false]
    odom0_queue_size: 10
    imu0: /imu/data
    imu0_config: [false, false, false,  false, false, true,
                  false, false, false,  false, false, false,  false, false, false]
    imu0_queue_size: 10
    imu0_remove_gravitational_acceleration: true
    # The AHRS yaw relative to its first reading: the filter's odom frame starts at the
    # spawn heading, as WO's does; the AHRS's absolute heading error (0.015 rad, wandering
    # over minutes) would otherwise be a constant heading offset of the whole track.
    imu0_relative: true
    # The AHRS yaw (imu0, fused relative) gets a Gauss-Markov error state; the wheels' and the
    # gyro's yaw rates each a bias state. The numbers are the sensors' specifications
    # (mario_sim/sensor_models.py ImuNoise: AHRS wander 0.015 rad, tau 120 s, white 6 mrad;
    # gyro 4 mrad/s white, bias 2 mrad/s over 300 s, walk 2 sigma^2 / tau) and the wheels'
    # measured rate noise (1.2e-4 (rad/s)^2) and field yaw-rate bias (2-4 mrad/s). rate_noise
    # is a floor: a message that states a larger variance is taken at its word (the base
    # states 0.05 rad/s for the wheels' yaw rate, and that governs).
    heading_bias:
      heading_source: imu0
      bias_sigma: 0.015
      bias_tau: 120.0
      noise: 0.006
      yaw_acceleration_noise: 1.0
      rate_sources: [odom0, imu0]
      rate_noise: [0.011, 0.004]
      rate_bias_walk: [1.0e-7, 2.7e-8]
      rate_bias_sigma: [0.003, 0.002]
