# The Jetson's half: stereo VO and teleop (the ZED's images stay on the Jetson; /vo/odom and
# /cmd_vel cross the robot link). Same Fast DDS profile, with this host's interface and address.
graph: robot_jetson
domain_id: 17
discovery: system_default
use_sim_time: false
nodes:
  vo:     {node: vo, params_file: mario_vo/config/vo.yaml}
  teleop: {node: teleop, name: teleop_twist_joy_node, params_file: mario_teleop/config/teleop.yaml}
