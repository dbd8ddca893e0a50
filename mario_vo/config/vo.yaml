# stereo_vo node (mario_vo.vo_node). libviso2 names and defaults; see docs/vo.md.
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
    max_features: 2
    ransac_iters: 200
    inlier_threshold_px: 2.0
    gn_iters: 12
    reweighting: true
    min_matches: 6
    seed: 0
    blank_std: 2.0
    black_mean: 8.0
    # MARIO extension (docs/vo.md, Keyframes): match up to N pairs against one keyframe;
    # 1 = libviso2's frame to frame. 3 halved the twin's VO error offline at 0.5 m/s and
    # 10 Hz (through the graph one drive of two); KITTI's 1.2 m between pairs is better at 1.
    # With max_features: 8 as well it fell 1.9-2.9x offline on four twin drives (through
    # the graph 0.23 -> 0.19 % on one); the switch waits for the camera rows' re-measurement
    keyframe_max_frames: 1
