# SVO + WO + IMU + GPS: thesis Table 8.1 case (D) with the RTK-GPS of thesis 8.4, on
# svo_wo_imu.yaml (the camera default, with its heading filter) plus GPS, which the heading
# filter takes too: its track states (track_source, fix_source; docs/fusion.md, *The GPS
# track in the heading filter*) let the fixes at each headland correct the heading the AHRS
# bent in the alley, not the position only. Until 24 Dec this file was svo_wo_imu_rl.yaml +
# GPS (no heading filter); that is `--fusion svo_wo_imu_rl --set` the odom2 lines below.
# For the thesis's best row (SVO_ANFIS-Filtered + WO + IMU) point odom0 at the smoothed,
# corrected VO (/vo/odom_filtered, from svo_filtered.yaml).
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
    # The AHRS yaw (imu0, fused relative) gets a Gauss-Markov error state; the wheels' and
    # the gyro's yaw rates each a bias state. AHRS and gyro: their specifications
    # (mario_sim/sensor_models.py ImuNoise: AHRS wander 0.015 rad, tau 120 s, white 6 mrad;
    # gyro 4 mrad/s white, bias 2 mrad/s over 300 s, walk 2 sigma^2 / tau). VO: its rate at
    # the variance each frame states (about 4 mrad/s; rate_noise is only a floor, and a failed
    # frame states 1 (rad/s)^2), and no bias (sigma and walk 0): stereo VO's heading error is
    # the random walk of its frames' errors, which their stated variance already carries. A
    # bias prior (0.5 mrad/s until 25 Dec) let the filter call any slow disagreement with the
    # AHRS VO's bias, and down a 78 m alley the AHRS won (docs/fusion.md, *VO's yaw rate has
    # no bias*). The wheels and the second hypothesis: as in wo_imu.yaml.
    heading_bias:
      heading_source: imu0
      bias_sigma: 0.015
      bias_tau: 120.0
      noise: 0.006
      yaw_acceleration_noise: 1.0
      rate_sources: [odom0, odom1, imu0]
      rate_noise: [0.001, 0.011, 0.004]
      rate_bias_walk: [0.0, 1.0e-7, 2.7e-8]
      rate_bias_sigma: [0.0, 0.003, 0.002]
      rate_turn_noise: [0.0, 0.00275, 0.0]
      exact_rate_source: odom1
      exact_rate_noise: 0.002
      min_probability: 1.0e-30
      # The GPS track (a MARIO extension): VO's body velocity, turned by the filter's
      # heading, is a planar track; /odometry/gps corrects it, and through the track the
      # heading and the AHRS's error. track_noise: the track's drift other than the
      # heading's, 0.002 m^2/m (0.4 m over a 78 m alley: VO's 0.3-0.7 % of distance), set
      # from VO's figures, not from these drives; 0.0005 and 0.008 were measured too.
      track_source: odom0
      fix_source: odom2
      track_noise: 0.002
      fix_rejection_threshold: 4.0
    # GPS (thesis 8.4): navsat_transform's /odometry/gps, the robot origin's absolute x, y in
    # this frame with the fix's own covariance (RTK: cm; float/single: metres). Not
    # differential: GPS is the one source that does not drift. The Mahalanobis gate
    # (standard deviations) refuses multipath and float jumps while the filter is sure of
    # itself and relaxes as its covariance grows in an outage; odomN_pose_max_step (*here*)
    # spreads the pull of a fix that returns after an outage over several updates, so the
    # estimate does not jump under the controllers (docs/fusion.md, *GPS*).
    odom2: /odometry/gps
    odom2_config: [true, true, false,  false, false, false,
                  false, false, false,  false, false, false,  false, false, false]
    odom2_queue_size: 10
    odom2_pose_rejection_threshold: 4.0
    odom2_pose_max_step: 0.1
    odom2_timeout: 2.0
