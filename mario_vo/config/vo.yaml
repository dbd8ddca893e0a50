# stereo_vo node (mario_vo.vo_node): the robot's VO (the Jetson's, and the twin's in `mario
# launch sim` and `mario drive`). libviso2's names and defaults, but for two settings that
# belong to this robot (slow for its 10 Hz camera) and not to the method: max_features and
# keyframe_max_frames below. `mario vo-eval` (KITTI) runs the library's, libviso2's, defaults.
# See docs/vo.md.
stereo_vo:
  ros__parameters:
    # left camera_link in base_link: [x, y, z, roll, pitch, yaw] (m, rad), camera_link x forward;
    # the optical frame (z forward, x right, y down) is derived from it
    camera_in_base: [0.22, 0.06, 0.45, 0.0, 0.0, 0.0]
    odom_frame_id: odom
    base_frame_id: base_link
    max_pending: 8
    nms_n: 3
    nms_tau: 50.0
    match_binsize: 50
    match_radius: 200
    match_disp_tolerance: 2
    outlier_disp_tolerance: 5.0
    outlier_flow_tolerance: 5.0
    half_resolution: true
    match_predict_tolerance: 6.0
    refinement: 2
    min_disparity_px: 0.5
    bucket_width: 50
    bucket_height: 50
    # libviso2: 2 per bucket. 8 take the RANSAC draw out of the result (docs/vo.md, Keyframes)
    max_features: 8
    ransac_iters: 200
    inlier_threshold_px: 2.0
    gn_iters: 12
    reweighting: true
    min_matches: 6
    seed: 0
    blank_std: 2.0
    black_mean: 8.0
    # MARIO extension (docs/vo.md, Keyframes): match up to N pairs against one keyframe;
    # 1 = libviso2's frame to frame. With 8 per bucket, on five seeds of orchard-loop:20x3
    # through the graph VO's 2-D drift fell on every seed, median 0.35 -> 0.10 %; offline
    # 1.9-2.9x on four twin drives. KITTI's 1.2 m between pairs is better at 1.
    keyframe_max_frames: 3
