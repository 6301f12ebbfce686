"""Parameters of the sim node (declared by the node, loaded by the in-process runner)."""

from bruce_common.params import CONTROL_RATE, FIFO_PRIORITY, Param, realtime_params

NODE_NAME = "bruce_sim"
TERRAINS = ("flat", "slats", "slope", "soft", "sliding")

SIM_PARAMS = (
    *realtime_params((0,), FIFO_PRIORITY, trace=True),
    # time
    Param("physics_dt", "float", 0.0005, "physics step [s]", min=1e-5, max=0.005),
    CONTROL_RATE,  # sensors published and one control period simulated per tick
    Param("clock_rate_hz", "float", 100.0, "/clock publish rate [Hz] (the nodes stamp their outputs with the state's "
          "time; /clock serves timers, watchdogs and tools, and each message costs every use_sim_time node)",
          min=1.0, max=4000.0),
    Param("time_mode", "str", "realtime", "realtime: paced to the wall clock; lockstep: waits for the "
          "command of each tick", choices=("realtime", "lockstep")),
    Param("lockstep_timeout_s", "float", 1.0, "wall time to wait for a tick's command before advancing anyway "
          "(counted): a stalled controller costs one period of the robot's time per timeout, so a pause of the "
          "machine shorter than this changes nothing", min=0.0001, max=60.0),
    Param("wait_for_first_command", "bool", True, "hold time at 0 (robot in its start pose, sensors "
          "published) until the first valid command arrives, like a robot on its stand"),
    Param("start_paused", "bool", False, "start paused (sensors published at t = 0) until a /sim/step request "
          "resumes: an observer, e.g. a scenario's probe, connects before the robot's time starts"),
    Param("held_publish_rate_hz", "float", 50.0, "while time is held (waiting for the first command, or paused) "
          "the sensors of the held instant are published again at this wall-clock rate, for subscribers that "
          "match late; at the control rate they flooded the controller and a lagging observer", min=1.0,
          max=4000.0),
    Param("real_time_factor", "float", 1.0, "target sim/wall ratio in realtime mode", min=0.01, max=100.0),
    Param("settle_time_s", "float", 1.0, "after a reset, simulate this long with the joints PD-held at "
          "the stand pose, then restart time at 0: the run starts from a settled stance", min=0.0, max=10.0),
    Param("settle_kp", "float", 60.0, "joint stiffness of the settling hold [N m/rad]", min=0.0, max=500.0),
    Param("settle_kd", "float", 3.0, "joint damping of the settling hold [N m s/rad]", min=0.0, max=20.0),
    # actuation
    Param("command_timeout_s", "float", 0.02, "no fresh command for this long -> damping [s]",
          min=0.001, max=10.0),
    Param("damping_kd", "float", 1.0, "joint damping of the DAMPING mode [N m s/rad]", min=0.0, max=20.0),
    Param("kp_max", "float", 500.0, "largest accepted joint kp [N m/rad]", min=0.0, max=10000.0),
    Param("kd_max", "float", 20.0, "largest accepted joint kd [N m s/rad]", min=0.0, max=1000.0),
    Param("joint_damping", "float", 0.0, "viscous friction in every leg joint [N m s/rad]", min=0.0, max=5.0),
    Param("model_file", "str", "", "MJCF of the simulated (\"true\") robot ('' = the nominal model; e.g. the "
          "perturbed robot `bruce sysid run` writes)"),
    Param("mass_scale", "float", 1.0, "scales every link mass and inertia of the simulated robot "
          "(the controllers' model stays nominal)", min=0.2, max=5.0),
    # contact and terrain
    Param("terrain", "str", "flat", "scene variant", choices=TERRAINS),
    Param("terrain_height", "float", 0.01, "slat height [m]", min=0.0, max=0.1),
    Param("terrain_seed", "int", 0, "seed of the random slats", min=0, max=2**31 - 1),
    Param("slope_deg", "float", 5.0, "slope angle [deg]", min=-30.0, max=30.0),
    Param("friction", "float", 1.0, "ground sliding friction coefficient", min=0.01, max=5.0),
    Param("contact_timeconst", "float", 0.005, "contact softness: solref time constant [s]",
          min=0.001, max=0.5),
    Param("contact_dampratio", "float", 1.0, "contact solref damping ratio", min=0.1, max=10.0),
    Param("soft_timeconst", "float", 0.02, "solref time constant of the soft terrain [s]",
          min=0.001, max=0.5),
    Param("sliding_friction", "float", 0.4, "board-to-floor friction of the sliding terrain",
          min=0.0, max=2.0),
    # sensors
    Param("contact_force_threshold", "float", 2.0, "foot switch closes above this normal force [N]",
          min=0.0, max=100.0),
    Param("imu_average", "bool", True, "the IMU reports the mean gyro and accelerometer over the control period "
          "(as a decimating IMU or the sensing board's frame average does) instead of the last physics step"),
    Param("sensor_noise", "bool", False, "add encoder/IMU noise, bias and quantisation"),
    Param("encoder_noise_std", "float", 0.0005, "joint position noise [rad]", min=0.0, max=1.0),
    Param("encoder_resolution", "float", 0.000383, "joint position quantum [rad] (14 bit)", min=0.0, max=0.1),
    Param("velocity_noise_std", "float", 0.02, "joint velocity noise [rad/s]", min=0.0, max=10.0),
    Param("gyro_noise_std", "float", 0.005, "gyro noise [rad/s]", min=0.0, max=1.0),
    Param("gyro_bias_std", "float", 0.002, "gyro bias, drawn once per run [rad/s]", min=0.0, max=1.0),
    Param("accel_noise_std", "float", 0.05, "accelerometer noise [m/s^2]", min=0.0, max=10.0),
    Param("accel_bias_std", "float", 0.02, "accelerometer bias, drawn once [m/s^2]", min=0.0, max=10.0),
    Param("seed", "int", 0, "seed of the sensor noise", min=0, max=2**31 - 1),
    # outputs
    Param("publish_ground_truth", "bool", True, "publish /sim/ground_truth (never used by controllers)"),
    Param("ground_truth_rate_hz", "float", 100.0, "/sim/ground_truth and /sim/com rate [Hz] (every n-th tick: "
          "choose a divisor of the control rate)", min=1.0, max=4000.0),
    Param("diagnostics_rate_hz", "float", 1.0, "/diagnostics rate [Hz]", min=0.1, max=100.0),
    Param("viewer", "bool", False, "open the interactive MuJoCo viewer (needs a display)"),
)
