# The robot graph's NUC half when a Jetson runs VO and teleop (docs/hw.md, "Two computers"):
# drivers, base and fusion here; discovery from FASTRTPS_DEFAULT_PROFILES_FILE (static peers
# on the robot link, deploy/fastdds_robot.xml), which `system_default` leaves to Fast DDS.
graph: robot_nuc
domain_id: 17
discovery: system_default
use_sim_time: false
nodes:
  hw:     {node: hw, params_file: mario_hw/config/hw.yaml, respawn: true, respawn_delay_s: 2.0}
  joy:    {node: joy, name: joy_node, params_file: mario_teleop/config/teleop.yaml, respawn: true, respawn_delay_s: 2.0}
  base:   {node: base, params_file: mario_base/config/base.yaml}
  fusion: {node: fusion, params_file: mario_fusion/config/svo_wo_imu.yaml}
