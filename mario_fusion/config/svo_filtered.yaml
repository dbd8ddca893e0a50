# Thesis ch. 8 case (A): the single-source EKF stage that smooths the ANFIS-corrected VO
# (SVO_ANFIS -> SVO_ANFIS-Filtered). Publishes /vo/odom_filtered (odometry_topic) so it can
# run beside the main filter; start it under its own name: -r __node:=vo_smoother.
# mario_fusion ekf_filter_node parameters (robot_localization names; see docs/fusion.md).
/**:
  ros__parameters:
    use_sim_time: true
    frequency: 30.0
    # Publish VO's frames, not predictions between them: a filter fed this topic differences
    # consecutive messages (svo_wo_imu.yaml), and a prediction published while VO was behind,
    # followed 17 ms later by the pose VO then gave, read as a confident 1 m/s step. At 0.1 s
    # (VO's frame period) any late frame did it; at 0.25 s a VO hiccup of 0.29 s did it
    # once on the 25x15 rectangle and cost the chain fed this topic 0.13 against 0.085 m
    # (docs/drift.md, *The Filtered stage states VO's rate*). After an outage longer than
    # this the filter predicts, as robot_localization's does.
    sensor_timeout: 1.0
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
    # turn every step after a corner the wrong way. And the twist: a filter fed this topic
    # takes the yaw rate each message states (svo_wo_imu.yaml's heading filter), and from
    # the poses alone the state's rate lags VO's by 38 mrad/s RMS at a stated 0.19 rad/s,
    # which left that filter's heading to the AHRS (docs/drift.md, *The Filtered stage
    # states VO's rate*). With the twist the state's rate is VO's, at VO's variance.
    odom0_config: [true, true, true,  true, true, true,
                  true, true, true,  true, true, true,  false, false, false]
    odom0_queue_size: 10
