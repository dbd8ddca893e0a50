# Parameters of the MuJoCo twin node (mario_sim.twin_node). Units in the names.
/**:
  ros__parameters:
    world: orchard          # flat | orchard
    seed: 0                 # world, terrain, robot imperfections and sensor noise
    conditions: ideal       # ideal | field | harsh (docs/sim.md); any field of the preset
                            # can be set here by name, e.g. rut_depth_m: 0.05
    rows: 4                 # orchard: tree rows along +x, row_spacing_m apart
    row_length_m: 78.0
    row_spacing_m: 3.0
    tree_spacing_m: 2.0
    real_time_factor: 0.0   # 0 = as fast as possible (headless); 1.0 = wall time
    joint_state_rate_hz: 50.0
    imu_rate_hz: 50.0
    ground_truth_rate_hz: 50.0
    gps_rate_hz: 5.0
    clock_rate_hz: 50.0     # sim-time resolution for the other nodes' timers
    camera: "off"           # off | vga | hd720
    camera_rate_hz: 10.0
    image_encoding: mono8   # mono8 | rgb8
    image_noise_std: 2.0
    command_timeout_s: 0.5  # the motor controllers' own watchdog
