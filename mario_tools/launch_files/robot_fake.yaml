# The hardware graph against emulated devices (`mario launch robot --fake-devices`): the same
# nodes as robot.yaml, plus mario_hw.fake_devices, which puts a HerkuleX servo bus, two
# RoboClaw controllers, a Razor IMU and a PS3 pad on pseudo-terminals under
# LOG_DIR/fake-devices/ (every node runs in LOG_DIR, so the relative ports below resolve
# there). Try the robot configuration without a robot: nothing moves but bytes.
#
# Localhost-only on a free domain (unlike robot.yaml): emulated devices need no operator
# station, and nothing on the network can drive them. `--enable route` drives a route on
# wheel odometry (there is no ground truth on a robot); what each device was told is in
# LOG_DIR/fake-devices/state.json. Schema: docs/launch.md.
graph: robot_fake
domain_id: auto
discovery: localhost
use_sim_time: false
nodes:
  devices: {module: mario_hw.fake_devices, args: [--dir, fake-devices]}
  hw:     {node: hw, params_file: mario_hw/config/hw.yaml, respawn: true, respawn_delay_s: 2.0,
           params: {servo_port: fake-devices/servos, motor_port: fake-devices/motors,
                    imu_port: fake-devices/imu}}
  joy:    {node: joy, name: joy_node, params_file: mario_teleop/config/teleop.yaml, respawn: true, respawn_delay_s: 2.0,
           params: {dev: fake-devices/js0}}
  teleop: {node: teleop, name: teleop_twist_joy_node, params_file: mario_teleop/config/teleop.yaml}
  base:   {node: base, params_file: mario_base/config/base.yaml}
  fusion: {node: fusion, params_file: mario_fusion/config/wo_imu.yaml}  # wheel odom + IMU
  route:  {node: route, required: true, enabled: false,
           params: {pose_topic: /wheel/odom, anchor: start}}   # exits 0 when the route is done
  recorder: {module: mario_tools.bag.record_node, enabled: false,   # `mario drive --driver hw-fake`
             args: [-o, drive-bag, /joint_commands, /joint_states, /wheel/odom, /imu/data, /odometry/filtered]}
