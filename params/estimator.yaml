# bruce_estimator: generated from bruce_estimator.config.ESTIMATOR_PARAMS by scripts/gen_params_yaml.py; edit values here.
bruce_estimator:
  ros__parameters:
    cpu_affinity: []  # pin every thread of this process to these CPUs ([] = no pinning)
    sched_fifo_priority: 0  # run every thread of this process under SCHED_FIFO at this priority (0 = the normal scheduler; needs an rtprio limit or CAP_SYS_NICE, else a warning and the normal scheduler)
    lock_memory: false  # mlockall the process's memory at start-up (no page fault in the loop; needs a memlock limit or CAP_IPC_LOCK, else a warning)
    model_file: ""  # MJCF the controller's model is built from ('' = the nominal bruce_description model; e.g. the identified model from `bruce sysid`)
    orientation_gain: 0.5  # accelerometer correction of the attitude [1/s] (time constant of the tilt convergence = 1/gain)
    gyro_bias_gain: 0.05  # integral gain of the gyro-bias estimate [1/s^2]
    gyro_bias_still_rate: 0.2  # the gyro bias is learnt only while the robot stands still: both feet in contact, |gyro| below this [rad/s] ...
    gyro_bias_still_accel: 0.5  # ... and |f| within this of g [m/s^2]
    accel_compensation_tc: 0.05  # the attitude correction uses the specific force minus the base acceleration from the leg kinematics, low-passed with this time constant; 0 = off (f taken as gravity) [s]
    dcm_angular_momentum: true  # the DCM from the angular momentum about the stance point (xi = c + (c' + (L x e_z) / (m h)) / omega, L the centroidal angular momentum from the joint velocities, the ALIP's state: the swing leg's momentum is not read as CoM velocity); false = c + c' / omega
    accel_gate: 3.0  # skip the attitude correction when |f| differs from g by more than this [m/s^2]
    init_samples: 50  # samples of specific force averaged for the initial attitude
    init_accel_tolerance: 0.3  # start-up: a sample is quiet when |f| is within this of g [m/s^2]
    init_gyro_tolerance: 0.05  # start-up: ... and |gyro| below this [rad/s]
    init_height_from_feet: true  # at start-up put the base at the height where the lowest sole point is on z = 0 (else keep the given initial position)
    velocity_gain: 10.0  # pull of the base velocity to the stance-leg kinematics [1/s]
    slip_velocity_gate: 0.15  # kinematic velocity innovations larger than this are down-weighted by (gate / |innovation|)^2 (a sliding stance foot, a hard touchdown); 0 = off [m/s]
    position_gain: 20.0  # pull of the base position to the stance-leg kinematics [1/s]
    contact_debounce_on: 2  # samples a foot switch must stay closed to count as contact
    contact_debounce_off: 2  # samples a foot must stay open to count as lifted
    input_timeout_s: 0.05  # no joint input for this long of the robot's time (the node's clock: /clock with use_sim_time, else the system clock), seen at two 50 Hz checks in a row -> state invalid [s]
    max_dt: 0.05  # larger gaps between samples are not integrated over [s]
    min_com_height: 0.1  # lower bound of the CoM height used for omega [m]
    odom_decimation: 10  # publish /odom every N published estimates
    composed_state_rate_hz: 100.0  # in bruce-control (the controller in the same process takes every estimate) /robot_state is published at this rate of the robot's time, on its multiples; a stand-alone estimator publishes every estimate [Hz]
    sensor_queue_depth: 1  # samples kept per sensor stream while the node is busy (QoS depth): 1 estimates from the newest after a stall of the machine, a deeper queue works off a backlog of stale samples first, each a control tick late (real time, 500 Hz: a 3 ms stall cost 8 ticks over 2 ms)
    sensor_qos_reliable: false  # read /joint_states, /imu and /foot_contacts reliably: the sim's lockstep, where every sample counts (the launcher sets it for the sim). False: best effort, which takes the hardware's best-effort sensor streams (a reliable one blocked the BEAR bus thread 74 ms once, mid-run) and a reliable writer too
    sync_inputs_by_stamp: false  # pair a joint state with the IMU and foot-switch samples of the same stamp (held until they arrive, or until the next joint state): the sim stamps the three with its tick, so its estimates do not depend on the order DDS delivers them in (lockstep is repeatable to the bit); the launcher sets it for the sim. False: the latest samples (the hardware's sources have their own clocks)
