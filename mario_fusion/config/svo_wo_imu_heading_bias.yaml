# Thesis Table 8.1, case (D) SVO + WO + IMU (svo_wo_imu_rl.yaml) with the heading filter's bias
# states (heading_bias, a MARIO extension; docs/fusion.md, *A heading filter with bias states*):
# the heading from the AHRS, VO's yaw rate and the gyro's, each with its error state. Opt-in:
# `mario drive --camera vga --fusion svo_wo_imu_heading_bias`.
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
    # The AHRS yaw (imu0, fused relative) gets a Gauss-Markov error state; the gyro's yaw
    # rate a bias state. AHRS and gyro: their specifications (mario_sim/
    # sensor_models.py ImuNoise: AHRS wander 0.015 rad, tau 120 s, white 6 mrad; gyro 4 mrad/s
    # white, bias 2 mrad/s over 300 s, walk 2 sigma^2 / tau). VO: its rate at the variance each
    # frame states (about 4 mrad/s; rate_noise is only a floor, and a failed frame states
    # 1 (rad/s)^2), and no bias (sigma and walk 0): its heading error is the random walk of
    # its frames' errors, which their stated variance carries (docs/fusion.md, *VO's yaw
    # rate has no bias*; a 0.5 mrad/s bias prior until 25 Dec).
    heading_bias:
      heading_source: imu0
      bias_sigma: 0.015
      bias_tau: 120.0
      noise: 0.006
      yaw_acceleration_noise: 1.0
      rate_sources: [odom0, imu0]
      rate_noise: [0.001, 0.004]
      rate_bias_walk: [0.0, 2.7e-8]
      rate_bias_sigma: [0.0, 0.002]
