# bruce_bear_driver: generated from bruce_bear_driver.config.DRIVER_PARAMS by scripts/gen_params_yaml.py; edit values here.
bruce_bear_driver:
  ros__parameters:
    port: "/dev/ttyUSB0"  # serial device of the RS-485 dongle
    baud: 8000000  # bus baud rate
    port_wait_s: 10.0  # wait this long for the serial device to appear [s]
    motor_ids: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]  # BEAR ids in joint order (right leg yaw, differential pair, knee, ankle; then left)
    homing_offsets: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # motor position at joint zero [rad], motor order
    torque_constant: 0.35  # iq to output torque [N m/A]
    i_max: 30.0  # motor current limit written at start-up [A]
    i_margin: 0.1  # commanded iq stays this far inside i_max [A]
    position_min: [-1.5707963267948966, -0.4, -0.7853981633974483, -2.5, -1.5, -1.5707963267948966, -0.4, -0.7853981633974483, -2.5, -1.5]  # joint lower limits, enforced in software [rad]
    position_max: [1.5707963267948966, 2.5, 0.7853981633974483, 0.0, 1.5, 1.5707963267948966, 2.5, 0.7853981633974483, 0.0, 1.5]  # joint upper limits, enforced in software [rad]
    velocity_max: 25.0  # joint speed beyond this -> damping [rad/s]
    temperature_max: 80.0  # winding temperature beyond this -> damping [deg C]
    bus_rate_hz: 1000.0  # bulk transactions per second
    bus_timeout_s: 0.002  # per-transaction reply timeout [s]
    bus_retries: 1  # retries of a failed transaction (bounded)
    max_failed_cycles: 9  # more failed bulk cycles in a row -> damping and FAULT
    ping_attempts: 3  # pings per motor (and tries of the first bulk transaction) at start-up before it counts as missing
    estop_wait_s: 30.0  # wait this long for a tripped E-stop at start-up [s]
    estop_poll_hz: 10.0  # torque_enable read rate (one motor per poll, round robin) [Hz]
    command_timeout_s: 0.02  # no fresh /joint_commands for this long -> damping [s]
    damping_kd: 1.0  # motor damping gain written at start-up [N m s/rad]
    motor_watchdog_us: 100000  # the BEAR's own communication watchdog [us]
    encoder_filter_alpha: 1.0  # low-pass weight of the new encoder sample (1 = off; the vendor uses 0.9)
    diagnostics_rate_hz: 1.0  # /diagnostics rate [Hz]
