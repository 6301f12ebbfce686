# bruce_sim: generated from bruce_sim.config.SIM_PARAMS by scripts/gen_params_yaml.py; edit values here.
bruce_sim:
  ros__parameters:
    cpu_affinity: [0]  # pin every thread of this process to these CPUs ([] = no pinning)
    sched_fifo_priority: 50  # run every thread of this process under SCHED_FIFO at this priority (0 = the normal scheduler; needs an rtprio limit or CAP_SYS_NICE, else a warning and the normal scheduler)
    lock_memory: false  # mlockall the process's memory at start-up (no page fault in the loop; needs a memlock limit or CAP_IPC_LOCK, else a warning)
    trace_file: ""  # write a wall-clock trace of the control loop's events to this .npz at shutdown ('' = off; read by scripts/trace_latency.py)
    physics_dt: 0.0005  # physics step [s]
    clock_rate_hz: 100.0  # /clock publish rate [Hz] (the nodes stamp their outputs with the state's time; /clock serves timers, watchdogs and tools, and each message costs every use_sim_time node)
    time_mode: "realtime"  # realtime: paced to the wall clock; lockstep: waits for the command of each tick
    lockstep_timeout_s: 1.0  # wall time to wait for a tick's command before advancing anyway (counted): a stalled controller costs one period of the robot's time per timeout, so a pause of the machine shorter than this changes nothing
    wait_for_first_command: true  # hold time at 0 (robot in its start pose, sensors published) until the first valid command arrives, like a robot on its stand
    start_paused: false  # start paused (sensors published at t = 0) until a /sim/step request resumes: an observer, e.g. a scenario's probe, connects before the robot's time starts
    held_publish_rate_hz: 50.0  # while time is held (waiting for the first command, or paused) the sensors of the held instant are published again at this wall-clock rate, for subscribers that match late; at the control rate they flooded the controller and a lagging observer
    real_time_factor: 1.0  # target sim/wall ratio in realtime mode
    settle_time_s: 1.0  # after a reset, simulate this long with the joints PD-held at the stand pose, then restart time at 0: the run starts from a settled stance
    settle_kp: 60.0  # joint stiffness of the settling hold [N m/rad]
    settle_kd: 3.0  # joint damping of the settling hold [N m s/rad]
    command_timeout_s: 0.02  # no fresh command for this long -> damping [s]
    damping_kd: 1.0  # joint damping of the DAMPING mode [N m s/rad]
    kp_max: 500.0  # largest accepted joint kp [N m/rad]
    kd_max: 20.0  # largest accepted joint kd [N m s/rad]
    joint_damping: 0.0  # viscous friction in every leg joint [N m s/rad]
    model_file: ""  # MJCF of the simulated ("true") robot ('' = the nominal model; e.g. the perturbed robot `bruce sysid run` writes)
    mass_scale: 1.0  # scales every link mass and inertia of the simulated robot (the controllers' model stays nominal)
    terrain: "flat"  # scene variant
    terrain_height: 0.01  # slat height [m]
    terrain_seed: 0  # seed of the random slats
    slope_deg: 5.0  # slope angle [deg]
    friction: 1.0  # ground sliding friction coefficient
    contact_timeconst: 0.005  # contact softness: solref time constant [s]
    contact_dampratio: 1.0  # contact solref damping ratio
    soft_timeconst: 0.02  # solref time constant of the soft terrain [s]
    sliding_friction: 0.4  # board-to-floor friction of the sliding terrain
    contact_force_threshold: 2.0  # foot switch closes above this normal force [N]
    imu_average: true  # the IMU reports the mean gyro and accelerometer over the control period (as a decimating IMU or the sensing board's frame average does) instead of the last physics step
    sensor_noise: false  # add encoder/IMU noise, bias and quantisation
    encoder_noise_std: 0.0005  # joint position noise [rad]
    encoder_resolution: 0.000383  # joint position quantum [rad] (14 bit)
    velocity_noise_std: 0.02  # joint velocity noise [rad/s]
    gyro_noise_std: 0.005  # gyro noise [rad/s]
    gyro_bias_std: 0.002  # gyro bias, drawn once per run [rad/s]
    accel_noise_std: 0.05  # accelerometer noise [m/s^2]
    accel_bias_std: 0.02  # accelerometer bias, drawn once [m/s^2]
    seed: 0  # seed of the sensor noise
    publish_ground_truth: true  # publish /sim/ground_truth (never used by controllers)
    ground_truth_rate_hz: 100.0  # /sim/ground_truth and /sim/com rate [Hz] (every n-th tick: choose a divisor of the control rate)
    diagnostics_rate_hz: 1.0  # /diagnostics rate [Hz]
    viewer: false  # open the interactive MuJoCo viewer (needs a display)
