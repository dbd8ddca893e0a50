# mario_hw's hardware driver (mario_hw.params.HwParams; same names, SI units). Defaults shown.
# Wiring, udev names and calibration: docs/hw.md.
mario_hw:
  ros__parameters:
    servo_backend: herkulex          # herkulex (DRS-0101, the thesis's) | dynamixel (X series, Protocol 2.0)
    servo_port: /dev/mario/servos    # udev name (deploy/99-mario.rules)
    servo_baud: 115200               # DRS-0101 factory rate
    servo_ids: [1, 2, 3, 4]          # servo1..servo4: FR, FL, RL, RR
    servo_offsets_rad: [0.0, 0.0, 0.0, 0.0]   # joint angle at tick 512 (calibrate: docs/hw.md)
    servo_directions: [1, 1, 1, 1]   # -1 where the horn turns the wheel clockwise seen from above
    steer_limit_rad: 2.775073510670984   # ±159°: inside the DRS-0101's ±159.6° tick limits
    max_steer_rate_rad_s: 6.308418983112033  # 60° / 0.166 s: sets each S_JOG playtime
    motor_port: /dev/mario/motors
    motor_baud: 115200
    motor_addresses: [128, 129]      # 0x80: motor1 (M1), motor2 (M2); 0x81: motor3, motor4
    wheel_counts_per_rev: 3264.0     # encoder counts per wheel turn (measure: docs/hw.md)
    wheel_directions: [1, 1, 1, 1]   # -1 where positive counts roll the wheel backwards
    max_wheel_rate_rad_s: 15.289084247470326  # 146 RPM (28PA51G): commands beyond are clipped
    controller_timeout_s: 0.3        # RoboClaw serial timeout: motors stop if the NUC goes silent
    imu_enabled: true
    imu_port: /dev/mario/imu
    imu_baud: 57600                  # Razor AHRS firmware rate
    imu_frame_id: imu_link
    imu_mounting_rpy_rad: [0.0, 0.0, 0.0]   # board axes → imu_link (x fwd, components up)
    imu_yaw_offset_rad: 0.0
    imu_orientation_var: 0.0025      # razor_imu_9dof's covariances
    imu_gyro_var: 0.02
    imu_accel_var: 0.04
    loop_rate_hz: 50.0
    command_timeout_s: 0.5           # watchdog: no /joint_commands → wheels stop, steering holds
    reply_timeout_s: 0.015           # per transaction (a 26-byte round trip is 2.3 ms at 115200)
    retries: 2                       # extra attempts per transaction
    stop_after_failures: 3           # consecutive failed cycles of one device → wheels stop
    diagnostics_rate_hz: 1.0
