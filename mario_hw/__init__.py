"""The robot's hardware driver: HerkuleX (or Dynamixel) steering servos, RoboClaw-compatible
motor controllers and the Razor IMU over serial, behind the twin's topics (docs/hw.md)."""
