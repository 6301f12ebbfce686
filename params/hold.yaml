# bruce_hold: trivial joint-PD stand hold used for bring-up and the sim benchmark.
bruce_hold:
  ros__parameters:
    kp: 60.0  # joint stiffness [N m/rad]
    kd: 1.0   # joint damping [N m s/rad]
    sensor_qos_reliable: false  # true: read /joint_states reliably (the launcher sets it for the sim; the hardware is best effort)
