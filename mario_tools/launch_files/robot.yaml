# The hardware graph, run on the robot's computer: the hardware driver (servos, motor
# controllers, IMU over serial), the PS3 pad and teleop, the base controller and the EKF.
#
# Discovery is SUBNET on the fixed domain 17 so an operator station on the robot's network can
# see and drive it: on the station, `export ROS_DOMAIN_ID=17 ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`.
# Anyone on that subnet can then publish /cmd_vel: keep the robot on its own network, and use a
# copy with `discovery: localhost` when no station is needed. Wall-clock time, no /clock.
# The drivers respawn (a serial device or pad unplugged and plugged back); schema: docs/launch.md.
# Without a robot: `mario launch robot --fake-devices` (robot_fake.yaml). Wiring, udev names,
# the systemd unit and the NUC + Jetson split on static peers: docs/hw.md and deploy/.
graph: robot
domain_id: 17
discovery: subnet
use_sim_time: false
nodes:
  hw:     {node: hw, params_file: mario_hw/config/hw.yaml, respawn: true, respawn_delay_s: 2.0}
  joy:    {node: joy, name: joy_node, params_file: mario_teleop/config/teleop.yaml, respawn: true, respawn_delay_s: 2.0}
  teleop: {node: teleop, name: teleop_twist_joy_node, params_file: mario_teleop/config/teleop.yaml}
  base:   {node: base, params_file: mario_base/config/base.yaml}
  fusion: {node: fusion, params_file: mario_fusion/config/wo_imu.yaml}  # wheel odom + IMU
