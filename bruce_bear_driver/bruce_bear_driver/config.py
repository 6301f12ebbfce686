"""Parameters of the BEAR driver node and the sensing-board node."""

import math

from bruce_common.params import Ordered, Param, Schema, realtime_params

NODE_NAME = "bruce_bear_driver"
SENSOR_NODE_NAME = "bruce_sensor_board"

_LIMITS_MIN = [-math.pi / 2, -0.40, -math.pi / 4, -2.50, -1.50] * 2  # bruce_robot.md, per leg (joint space)
_LIMITS_MAX = [math.pi / 2, 2.50, math.pi / 4, 0.0, 1.50] * 2
# motor-space position limits BRUCE writes into the BEARs at start-up (hip yaw +-pi/2, the others +-3 rad)
_MOTOR_LIMITS_MIN = [-math.pi / 2, -3.0, -3.0, -3.0, -3.0] * 2
_MOTOR_LIMITS_MAX = [math.pi / 2, 3.0, 3.0, 3.0, 3.0] * 2

DRIVER_PARAMS = Schema((
    *realtime_params((0,)),
    Param("port", "str", "/dev/ttyUSB0", "serial device of the RS-485 dongle"),
    Param("baud", "int", 8000000, "bus baud rate", min=9600, max=12000000),
    Param("port_wait_s", "float", 10.0, "wait this long for the serial device to appear [s]", min=0.0, max=600.0),
    Param("motor_ids", "int_array", list(range(1, 11)), "BEAR ids in joint order (right leg yaw, differential "
          "pair, knee, ankle; then left)", length=10, min=0, max=253),
    Param("homing_offsets", "float_array", [0.0] * 10, "motor position at joint zero [rad], motor order",
          length=10, min=-100.0, max=100.0),
    Param("torque_constant", "float", 0.35, "iq to output torque [N m/A]", min=0.01, max=10.0),
    Param("i_max", "float", 30.0, "limit_i_max written at start-up; a goal iq beyond it is ignored by the BEAR [A]",
          min=0.1, max=60.0),
    Param("i_margin", "float", 0.1, "commanded iq stays this far inside i_max [A]", min=0.0, max=5.0),
    Param("position_min", "float_array", _LIMITS_MIN, "joint lower limits, enforced in software [rad]",
          length=10, min=-10.0, max=10.0),
    Param("position_max", "float_array", _LIMITS_MAX, "joint upper limits, enforced in software [rad]",
          length=10, min=-10.0, max=10.0),
    Param("motor_position_min", "float_array", _MOTOR_LIMITS_MIN, "limit_position_min written at start-up, motor "
          "order (not enforced by the BEAR in mode 3) [rad]", length=10, min=-100.0, max=100.0),
    Param("motor_position_max", "float_array", _MOTOR_LIMITS_MAX, "limit_position_max written at start-up, motor "
          "order [rad]", length=10, min=-100.0, max=100.0),
    Param("motor_velocity_max", "float", 50.0, "limit_velocity_max written at start-up; a goal velocity beyond it is "
          "ignored by the BEAR [rad/s]", min=1.0, max=1000.0),
    Param("velocity_margin", "float", 0.5, "commanded goal velocity stays this far inside motor_velocity_max "
          "[rad/s]", min=0.0, max=100.0),
    Param("velocity_max", "float", 25.0, "joint speed beyond this -> damping [rad/s]", min=0.1, max=200.0),
    Param("temperature_max", "float", 80.0, "winding temperature beyond this -> damping [deg C]", min=20.0,
          max=150.0),
    Param("id_gains", "float_array", [0.277, 0.061, 0.0], "p, i, d gains of the BEAR's id current loop, written "
          "at start-up (the vendor's)", length=3, min=0.0, max=1000.0),
    Param("iq_gains", "float_array", [0.277, 0.061, 0.0], "p, i, d gains of the BEAR's iq current loop, written "
          "at start-up (the vendor's)", length=3, min=0.0, max=1000.0),
    Param("velocity_gains", "float_array", [1.0, 0.0, 0.0], "p, i, d gains of the BEAR's velocity loop, written at "
          "start-up (the vendor's; unused in mode 3)", length=3, min=0.0, max=1000.0),
    Param("position_gains", "float_array", [60.0, 0.0, 1.0], "p, i, d gains of the BEAR's position loop, written "
          "at start-up (the vendor's; unused in mode 3)", length=3, min=0.0, max=1000.0),
    Param("damping_kd", "float", 1.0, "the BEAR's direct-force D gain, written once at start-up (force P and I "
          "are 0): the motor-side damping of DAMPING, FAULT and shutdown (its unit, N m or A per rad/s, is not "
          "documented)", min=0.0, max=20.0),
    Param("config_attempts", "int", 3, "writes of a config register before start-up gives up on its read-back",
          min=1, max=100),
    Param("bus_rate_hz", "float", 1000.0, "bulk transactions per second", min=1.0, max=4000.0),
    Param("publish_rate_hz", "float", 500.0, "/joint_states rate (the newest bus reading) [Hz]", min=1.0,
          max=4000.0),
    Param("bus_timeout_s", "float", 0.002, "per-transaction reply timeout, also the deadline of a write's retries "
          "[s]", min=0.0001, max=1.0),
    Param("bus_retries", "int", 1, "retries of a failed transaction (bounded)", min=0, max=10),
    Param("write_timeout_s", "float", 0.002, "serial write timeout of one attempt; a timed-out write is retried "
          "(at least once, then until bus_timeout_s) and counted [s]", min=0.0001, max=1.0),
    Param("max_failed_cycles", "int", 9, "more failed bulk cycles in a row -> damping and FAULT", min=0,
          max=10000),
    Param("ping_attempts", "int", 3, "pings per motor (and tries of the first bulk transaction) at start-up before "
          "it counts as missing", min=1, max=100),
    Param("estop_wait_s", "float", 30.0, "wait this long for a tripped E-stop to be released at start-up [s]",
          min=0.0, max=3600.0),
    Param("estop_poll_hz", "float", 10.0, "torque_enable read rate (one motor per poll, round robin), also the "
          "E-stop wait's rate at start-up [Hz]", min=0.1, max=1000.0),
    Param("kp_max", "float", 500.0, "largest accepted joint kp (the sim's bound) [N m/rad]", min=0.0, max=10000.0),
    Param("kd_max", "float", 20.0, "largest accepted joint kd (the sim's bound) [N m s/rad]", min=0.0, max=1000.0),
    Param("command_timeout_s", "float", 0.02, "no fresh /joint_commands for this long -> damping [s]",
          min=0.001, max=10.0),
    Param("encoder_filter_weight", "float", 0.9, "low-pass weight of the previous filtered value for the published "
          "position, velocity and torque (the vendor's 0.9; 0 = off)", min=0.0, max=0.99),
    Param("diagnostics_rate_hz", "float", 1.0, "/diagnostics rate [Hz]", min=0.1, max=100.0),
    Param("shutdown_timeout_s", "float", 1.0, "wait this long for the bus thread to stop at shutdown [s]",
          min=0.01, max=60.0),
), relations=(Ordered(("position_min", "position_max"), strict=True),
              Ordered(("motor_position_min", "motor_position_max"), strict=True)))

SENSOR_PARAMS = (
    Param("port", "str", "/dev/ttyACM0", "serial device of the sensing board (USB CDC)"),
    Param("baud", "int", 921600, "baud rate (ignored by USB CDC devices)", min=9600, max=12000000),
    Param("port_wait_s", "float", 10.0, "wait this long for the serial device to appear [s]", min=0.0, max=600.0),
    Param("frame_id", "str", "imu_link", "frame of the published Imu"),
    Param("read_timeout_s", "float", 0.01, "serial read timeout [s]", min=0.0001, max=1.0),
    Param("publish_rate_hz", "float", 500.0, "/imu (mean of the frames since the last message) and /foot_contacts "
          "(the newest) rate [Hz]", min=1.0, max=4000.0),
    Param("stale_timeout_s", "float", 0.05, "no valid frame for this long -> reported stale [s]", min=0.001,
          max=10.0),
    Param("gyro_std", "float", 0.005, "gyro noise std for the Imu covariance [rad/s]", min=0.0, max=1.0),
    Param("accel_std", "float", 0.05, "accelerometer noise std for the Imu covariance [m/s^2]", min=0.0,
          max=10.0),
    Param("shutdown_timeout_s", "float", 1.0, "wait this long for the reader thread to stop at shutdown [s]",
          min=0.01, max=60.0),
)
