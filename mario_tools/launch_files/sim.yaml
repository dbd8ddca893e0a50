# The twin graph: the MuJoCo digital twin in place of the hardware, the base controller, and
# (off by default, `mario launch sim --enable route`) the /cmd_vel sources.
#
# Localhost-only on a free random domain: concurrent drives and tests never cross-talk, and
# nothing on the network can publish /cmd_vel into a simulation. Every node runs on sim time
# from the twin's /clock. Each node reads its package's config file; params below are only
# where the sim graph differs. Schema: docs/launch.md.
graph: sim
domain_id: auto
discovery: localhost
use_sim_time: true
# numpy picks its SIMD code by CPU, and its AVX-512 exp, log, arctan2, power... differ from
# the AVX2 ones in the last bit; through the contact physics that moved a seeded 25x15
# drive's wheel odometry from 0.67 to 1.19 %. Every twin node runs numpy's AVX2 code, so a
# seeded drive gives the same figures on CPUs with and without AVX-512 (docs/sim.md,
# *The same drive on another CPU*). Your own NPY_DISABLE_CPU_FEATURES wins (empty: native).
env:
  NPY_DISABLE_CPU_FEATURES: "X86_V4 AVX512_ICL AVX512_SPR"
nodes:
  # wall-clock pace: a person, a joystick or any wall-clock source in the loop sends /cmd_vel
  # at a wall rate (drives and benches set real_time_factor 0 and run in lockstep instead)
  twin:   {node: twin, params_file: mario_sim/config/twin.yaml, params: {world: orchard, real_time_factor: 1.0}}
  base:   {node: base, params_file: mario_base/config/base.yaml}
  route:  {node: route, required: true, enabled: false}   # exits 0 when the route is done
  joy:    {node: joy, name: joy_node, params_file: mario_teleop/config/teleop.yaml, respawn: true, respawn_delay_s: 2.0, enabled: false}  # a pad may come and go
  teleop: {node: teleop, name: teleop_twist_joy_node, params_file: mario_teleop/config/teleop.yaml, enabled: false}
  vo:     {node: vo, params_file: mario_vo/config/vo.yaml, enabled: false, respawn: true, respawn_delay_s: 1.0}  # the robot's VO settings; back after a crash
  fusion: {node: fusion, params_file: mario_fusion/config/wo_imu.yaml, enabled: false}  # thesis case C
  navsat: {node: navsat, params_file: mario_fusion/config/navsat.yaml, remappings: {imu: /imu/data}, enabled: false}  # /gps/fix -> /odometry/gps
  drift:  {node: drift}   # /vo/odom + /vo/quality -> /vo/odom_corrected (shipped default model)
  vo_smoother: {node: fusion, name: vo_smoother, params_file: mario_fusion/config/svo_filtered.yaml, enabled: false}  # SVO_ANFIS-Filtered
  foxglove: {module: mario_tools.viz_node, enabled: false}  # live view on ws://127.0.0.1:8765
# --viz: the Foxglove live view, with the twin's stereo pair rendered so the view has images
# to show.
viz:
  twin: {real_time_factor: 1.0, camera: vga}
  foxglove: {}
