# Thesis Table 8.1, case (D) SVO + WO + IMU: VO x, y, z; WO x, y; IMU roll, pitch, yaw, with
# robot_localization's own parameters only: svo_wo_imu.yaml without the heading filter, as it
# shipped until 24 Dec. Opt-in (`mario drive --camera vga --fusion svo_wo_imu_rl`): the AHRS's
# wander is its heading, and on the ideal orchard loops it is worse than both VO and the wheels
# (docs/fusion.md, *With the camera*).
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
    two_d_mode: false
    # VO and WO both as motion (differenced poses: T_prev⁻¹ T_k, a body velocity), the heading
    # from the IMU. Fused as an absolute position, VO wins outright (its pose covariance is
    # mm) and the filter is VO and nothing else; and beside GPS two absolute sources that
    # drift differently pull the estimate between them (robot_localization warns too).
    # Every camera drive since the drive first fused VO ran these settings (they leaked in
    # from wo_imu.yaml until 22 Dec; docs/fusion.md, *Which settings the camera drives ran*).
    odom0: /vo/odom
    odom0_differential: true
    odom0_config: [true, true, true,  false, false, false,
                  false, false, false,  false, false, false,  false, false, false]
    odom0_queue_size: 10
    odom1: /wheel/odom
    odom1_differential: true
    odom1_config: [true, true, false,  false, false, false,
                  false, false, false,  false, false, false,  false, false, false]
    odom1_queue_size: 10
    imu0: /imu/data
    imu0_config: [false, false, false,  true, true, true,
                  false, false, false,  false, false, false,  false, false, false]
    imu0_queue_size: 10
    imu0_remove_gravitational_acceleration: true
    imu0_relative: true         # the first AHRS yaw is the zero, as in wo_imu.yaml
