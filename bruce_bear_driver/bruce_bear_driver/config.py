"""Parameters of the BEAR driver node and the sensing-board node."""

import math

from bruce_description.params import Param

NODE_NAME = "bruce_bear_driver"
SENSOR_NODE_NAME = "bruce_sensor_board"

_LIMITS_MIN = [-math.pi / 2, -0.40, -math.pi / 4, -2.50, -1.50] * 2  # bruce_robot.md, per leg
_LIMITS_MAX = [math.pi / 2, 2.50, math.pi / 4, 0.0, 1.50] * 2

DRIVER_PARAMS = (
    Param("port", "str", "/dev/ttyUSB0", "serial device of the RS-485 dongle"),
    Param("baud", "int", 8000000, "bus baud rate", min=9600, max=12000000),
    Param("port_wait_s", "float", 10.0, "wait this long for the serial device to appear [s]", min=0.0, max=600.0),
    Param("motor_ids", "int_array", list(range(1, 11)), "BEAR ids in joint order (right leg yaw, differential "
          "pair, knee, ankle; then left)", length=10, min=0, max=253),
    Param("homing_offsets", "float_array", [0.0] * 10, "motor position at joint zero [rad], motor order",
          length=10, min=-100.0, max=100.0),
    Param("torque_constant", "float", 0.35, "iq to output torque [N m/A]", min=0.01, max=10.0),
    Param("i_max", "float", 30.0, "motor current limit written at start-up [A]", min=0.1, max=60.0),
    Param("i_margin", "float", 0.1, "commanded iq stays this far inside i_max [A]", min=0.0, max=5.0),
    Param("position_min", "float_array", _LIMITS_MIN, "joint lower limits, enforced in software [rad]",
          length=10, min=-10.0, max=10.0),
    Param("position_max", "float_array", _LIMITS_MAX, "joint upper limits, enforced in software [rad]",
          length=10, min=-10.0, max=10.0),
    Param("velocity_max", "float", 25.0, "joint speed beyond this -> damping [rad/s]", min=0.1, max=200.0),
    Param("temperature_max", "float", 80.0, "winding temperature beyond this -> damping [deg C]", min=20.0,
          max=150.0),
    Param("bus_rate_hz", "float", 1000.0, "bulk transactions per second", min=1.0, max=4000.0),
    Param("bus_timeout_s", "float", 0.002, "per-transaction reply timeout [s]", min=0.0001, max=1.0),
    Param("bus_retries", "int", 1, "retries of a failed transaction (bounded)", min=0, max=10),
    Param("max_failed_cycles", "int", 9, "more failed bulk cycles in a row -> damping and FAULT", min=0,
          max=10000),
    Param("ping_attempts", "int", 3, "pings per motor (and tries of the first bulk transaction) at start-up before "
          "it counts as missing", min=1, max=100),
    Param("estop_wait_s", "float", 30.0, "wait this long for a tripped E-stop at start-up [s]", min=0.0,
          max=3600.0),
    Param("estop_poll_hz", "float", 10.0, "torque_enable read rate (one motor per poll, round robin) [Hz]",
          min=0.1, max=1000.0),
    Param("command_timeout_s", "float", 0.02, "no fresh /joint_commands for this long -> damping [s]",
          min=0.001, max=10.0),
    Param("damping_kd", "float", 1.0, "motor damping gain written at start-up [N m s/rad]", min=0.0, max=20.0),
    Param("motor_watchdog_us", "int", 100000, "the BEAR's own communication watchdog [us]", min=0,
          max=10000000),
    Param("encoder_filter_alpha", "float", 1.0, "low-pass weight of the new encoder sample (1 = off; the "
          "vendor uses 0.9)", min=0.01, max=1.0),
    Param("diagnostics_rate_hz", "float", 1.0, "/diagnostics rate [Hz]", min=0.1, max=100.0),
)

SENSOR_PARAMS = (
    Param("port", "str", "/dev/ttyACM0", "serial device of the sensing board (USB CDC)"),
    Param("baud", "int", 921600, "baud rate (ignored by USB CDC devices)", min=9600, max=12000000),
    Param("port_wait_s", "float", 10.0, "wait this long for the serial device to appear [s]", min=0.0, max=600.0),
    Param("frame_id", "str", "imu_link", "frame of the published Imu"),
    Param("read_timeout_s", "float", 0.01, "serial read timeout [s]", min=0.0001, max=1.0),
    Param("stale_timeout_s", "float", 0.05, "no valid frame for this long -> reported stale [s]", min=0.001,
          max=10.0),
    Param("gyro_std", "float", 0.005, "gyro noise std for the Imu covariance [rad/s]", min=0.0, max=1.0),
    Param("accel_std", "float", 0.05, "accelerometer noise std for the Imu covariance [m/s^2]", min=0.0,
          max=10.0),
)
