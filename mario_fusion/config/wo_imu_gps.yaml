# WO + IMU + GPS: thesis Table 8.1 case (C) with the RTK-GPS of thesis 8.4 as an absolute source,
# and wo_imu.yaml's heading filter.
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
    # The heading filter (heading_bias, a MARIO extension; docs/fusion.md, *Two hypotheses
    # about the wheels*): the AHRS yaw (imu0, fused relative) gets a Gauss-Markov error
    # state; the wheels' and the gyro's yaw rates each a bias state. The numbers are the sensors' specifications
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
      # The wheels' heading error grows with the turn: variance k^2 |turn| per sample, k from
      # the ideal twin's wheels, 3.5-6.3 mrad off after each U-turn of the orchard loops
      # (RMS 4.9 mrad per pi rad: k = 0.0049 / sqrt(pi) = 0.00275 rad^0.5; 0.006 until the
      # twin's integrator change, docs/fusion.md). Not applied to the gyro.
      rate_turn_noise: [0.00275, 0.0]
      # The second hypothesis: odom0 without bias, at the ideal wheels' white rate noise
      # (2 mrad/s: their heading drift over the 165 m loop, docs/fusion.md), its stated
      # variance not used. Each hypothesis keeps at least 1e-30 of probability (69 nats of
      # evidence): at 1e-6 the AHRS's bursts near the field's steel posts brought the rejected
      # no-bias hypothesis back for seconds at a time (docs/fusion.md).
      exact_rate_source: odom0
      exact_rate_noise: 0.002
      min_probability: 1.0e-30
    # GPS (thesis 8.4): navsat_transform's /odometry/gps, the robot origin's absolute x, y in
    # this frame with the fix's own covariance (RTK: cm; float/single: metres). Not
    # differential: GPS is the one source that does not drift. The Mahalanobis gate
    # (standard deviations) refuses multipath and float jumps while the filter is sure of
    # itself and relaxes as its covariance grows in an outage; odomN_pose_max_step (*here*)
    # spreads the pull of a fix that returns after an outage over several updates, so the
    # estimate does not jump under the controllers (docs/fusion.md, *GPS*).
    odom1: /odometry/gps
    odom1_config: [true, true, false,  false, false, false,
                  false, false, false,  false, false, false,  false, false, false]
    odom1_queue_size: 10
    odom1_pose_rejection_threshold: 4.0
    odom1_pose_max_step: 0.1
    odom1_timeout: 2.0
