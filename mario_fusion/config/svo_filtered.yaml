# Thesis ch. 8 case (A): the single-source EKF stage that smooths the ANFIS-corrected VO
# (SVO_ANFIS -> SVO_ANFIS-Filtered). Publishes /vo/odom_filtered (odometry_topic) so it can
# run beside the main filter; start it under its own name: -r __node:=vo_smoother.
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
    two_d_mode: false
    odometry_topic: /vo/odom_filtered
    odom0: /vo/odom_corrected
    # the pose whole (x, y, z and roll, pitch, yaw): svo_wo_imu.yaml differences the poses it
    # is given (T_prev⁻¹ T_k), so a track with an unestimated, constant orientation would
    # turn every step after a corner the wrong way
    odom0_config: [true, true, true,  true, true, true,
                  false, false, false,  false, false, false,  false, false, false]
    odom0_queue_size: 10
