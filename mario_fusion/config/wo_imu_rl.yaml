# Thesis Table 8.1, case (C) WO + IMU: wheel odometry x, y and IMU yaw, 2-D, with
# robot_localization's own parameters only: wo_imu.yaml without the heading filter, as it
# shipped until 23 Dec. Opt-in (`mario drive --fusion wo_imu_rl`): it is worse than the wheels
# alone on the ideal orchard loops (docs/fusion.md, *Never worse than the best source*).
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
