# bruce_bear_driver: generated from bruce_bear_driver.config.DRIVER_PARAMS by scripts/gen_params_yaml.py; edit values here.
bruce_bear_driver:
  ros__parameters:
    cpu_affinity: [0]  # pin every thread of this process to these CPUs ([] = no pinning)
    sched_fifo_priority: 0  # run every thread of this process under SCHED_FIFO at this priority (0 = the normal scheduler; needs an rtprio limit or CAP_SYS_NICE, else a warning and the normal scheduler)
    lock_memory: false  # mlockall the process's memory at start-up (no page fault in the loop; needs a memlock limit or CAP_IPC_LOCK, else a warning)
    port: "/dev/ttyUSB0"  # serial device of the RS-485 dongle
    baud: 8000000  # bus baud rate
    port_wait_s: 10.0  # wait this long for the serial device to appear [s]
    motor_ids: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]  # BEAR ids in joint order (right leg yaw, differential pair, knee, ankle; then left)
    homing_offsets: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # motor position at joint zero [rad], motor order
    torque_constant: 0.35  # iq to output torque [N m/A]
    i_max: 30.0  # limit_i_max written at start-up; a goal iq beyond it is ignored by the BEAR [A]
    i_margin: 0.1  # commanded iq stays this far inside i_max [A]
    position_min: [-1.5707963267948966, -0.4, -0.7853981633974483, -2.5, -1.5, -1.5707963267948966, -0.4, -0.7853981633974483, -2.5, -1.5]  # joint lower limits, enforced in software [rad]
    position_max: [1.5707963267948966, 2.5, 0.7853981633974483, 0.0, 1.5, 1.5707963267948966, 2.5, 0.7853981633974483, 0.0, 1.5]  # joint upper limits, enforced in software [rad]
    motor_position_min: [-1.5707963267948966, -3.0, -3.0, -3.0, -3.0, -1.5707963267948966, -3.0, -3.0, -3.0, -3.0]  # limit_position_min written at start-up, motor order (not enforced by the BEAR in mode 3) [rad]
    motor_position_max: [1.5707963267948966, 3.0, 3.0, 3.0, 3.0, 1.5707963267948966, 3.0, 3.0, 3.0, 3.0]  # limit_position_max written at start-up, motor order [rad]
    motor_velocity_max: 50.0  # limit_velocity_max written at start-up; a goal velocity beyond it is ignored by the BEAR [rad/s]
    velocity_margin: 0.5  # commanded goal velocity stays this far inside motor_velocity_max [rad/s]
    velocity_max: 25.0  # joint speed beyond this -> damping [rad/s]
    temperature_max: 80.0  # winding temperature beyond this -> damping [deg C]
    id_gains: [0.277, 0.061, 0.0]  # p, i, d gains of the BEAR's id current loop, written at start-up (the vendor's)
    iq_gains: [0.277, 0.061, 0.0]  # p, i, d gains of the BEAR's iq current loop, written at start-up (the vendor's)
    velocity_gains: [1.0, 0.0, 0.0]  # p, i, d gains of the BEAR's velocity loop, written at start-up (the vendor's; unused in mode 3)
    position_gains: [60.0, 0.0, 1.0]  # p, i, d gains of the BEAR's position loop, written at start-up (the vendor's; unused in mode 3)
    damping_kd: 1.0  # the BEAR's direct-force D gain, written once at start-up (force P and I are 0): the motor-side damping of DAMPING, FAULT and shutdown (its unit, N m or A per rad/s, is not documented)
    config_attempts: 3  # writes of a config register before start-up gives up on its read-back
    bus_rate_hz: 1000.0  # bulk transactions per second
    publish_rate_hz: 500.0  # /joint_states rate (the newest bus reading) [Hz]
    bus_timeout_s: 0.002  # per-transaction reply timeout, also the deadline of a write's retries [s]
    bus_retries: 1  # retries of a failed transaction (bounded)
    write_timeout_s: 0.002  # serial write timeout of one attempt; a timed-out write is retried (at least once, then until bus_timeout_s) and counted [s]
    max_failed_cycles: 9  # more failed bulk cycles in a row -> damping and FAULT
    ping_attempts: 3  # pings per motor (and tries of the first bulk transaction) at start-up before it counts as missing
    estop_wait_s: 30.0  # wait this long for a tripped E-stop to be released at start-up [s]
    estop_poll_hz: 10.0  # torque_enable read rate (one motor per poll, round robin), also the E-stop wait's rate at start-up [Hz]
    kp_max: 500.0  # largest accepted joint kp (the sim's bound) [N m/rad]
    kd_max: 20.0  # largest accepted joint kd (the sim's bound) [N m s/rad]
    command_timeout_s: 0.02  # no fresh /joint_commands for this long -> damping [s]
    encoder_filter_weight: 0.9  # low-pass weight of the previous filtered value for the published position, velocity and torque (the vendor's 0.9; 0 = off)
    diagnostics_rate_hz: 1.0  # /diagnostics rate [Hz]
    shutdown_timeout_s: 1.0  # wait this long for the bus thread to stop at shutdown [s]
