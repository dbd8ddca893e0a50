# navsat_transform (mario node navsat): /gps/fix + /imu + /odometry/filtered -> /odometry/gps.
# robot_localization's parameter names (docs/fusion.md, *GPS*); unknown names stop the node.
/**:
  ros__parameters:
    use_sim_time: true
    frequency: 30.0
    delay: 0.5                      # s after the first good fix before the datum is taken
    magnetic_declination_radians: 0.0   # the twin's AHRS yaw is already true (ENU) heading
    yaw_offset: 0.0                 # the IMU reads 0 facing east (ENU), as REP-103 asks
    zero_altitude: true             # 2-D filter: the altitude is not fused
    publish_filtered_gps: false
    use_odometry_yaw: false
    wait_for_datum: false
    use_local_cartesian: true       # ENU tangent plane at the datum (no UTM grid rotation)
    # The twin's antenna: on base_link (its /gps/fix is the base origin). On the robot, the
    # Piksi's position in base_link (m), tf2 not being available.
    antenna_offset: [0.0, 0.0, 0.0]
    # *here*: use RTK-fixed fixes only (σ ≤ 10 cm). Float and single-point fixes carry a
    # slowly wandering multipath bias (metres, tens of seconds) that consecutive fixes share;
    # the filter takes each fix as independent, so at 5 Hz it would follow the bias and do
    # worse than the wheels (orchard-loop:20x3, sky view: fused 1.2 % with them, WO 0.26 %).
    max_horizontal_std: 0.1
