# bruce_sensor_board: generated from bruce_bear_driver.config.SENSOR_PARAMS by scripts/gen_params_yaml.py; edit values here.
bruce_sensor_board:
  ros__parameters:
    port: "/dev/ttyACM0"  # serial device of the sensing board (USB CDC)
    baud: 921600  # baud rate (ignored by USB CDC devices)
    port_wait_s: 10.0  # wait this long for the serial device to appear [s]
    frame_id: "imu_link"  # frame of the published Imu
    read_timeout_s: 0.01  # serial read timeout [s]
    publish_rate_hz: 500.0  # /imu (mean of the frames since the last message) and /foot_contacts (the newest) rate [Hz]
    stale_timeout_s: 0.05  # no valid frame for this long -> reported stale [s]
    gyro_std: 0.005  # gyro noise std for the Imu covariance [rad/s]
    accel_std: 0.05  # accelerometer noise std for the Imu covariance [m/s^2]
    shutdown_timeout_s: 1.0  # wait this long for the reader thread to stop at shutdown [s]
