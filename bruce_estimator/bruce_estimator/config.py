"""Parameters of the estimator node (declared by the node, loaded by in-process runners)."""

from bruce_common.params import REALTIME_PARAMS, Param

NODE_NAME = "bruce_estimator"

ESTIMATOR_PARAMS = (
    *REALTIME_PARAMS,
    Param("model_file", "str", "", "MJCF the controller's model is built from ('' = the nominal "
          "bruce_description model; e.g. the identified model from `bruce sysid`)"),
    Param("orientation_gain", "float", 0.5, "accelerometer correction of the attitude [1/s] "
          "(time constant of the tilt convergence = 1/gain)", min=0.0, max=100.0),
    Param("gyro_bias_gain", "float", 0.05, "integral gain of the gyro-bias estimate [1/s^2]", min=0.0, max=10.0),
    Param("gyro_bias_still_rate", "float", 0.2, "the gyro bias is learnt only while the robot stands still: both "
          "feet in contact, |gyro| below this [rad/s] ...", min=0.0, max=10.0),
    Param("gyro_bias_still_accel", "float", 0.5, "... and |f| within this of g [m/s^2]", min=0.0, max=10.0),
    Param("accel_compensation_tc", "float", 0.05, "the attitude correction uses the specific force minus the "
          "base acceleration from the leg kinematics, low-passed with this time constant; 0 = off (f taken as "
          "gravity) [s]", min=0.0, max=1.0),
    Param("dcm_angular_momentum", "bool", True, "the DCM from the angular momentum about the stance point "
          "(xi = c + (c' + (L x e_z) / (m h)) / omega, L the centroidal angular momentum from the joint velocities, "
          "the ALIP's state: the swing leg's momentum is not read as CoM velocity); false = c + c' / omega"),
    Param("accel_gate", "float", 3.0, "skip the attitude correction when |f| differs from g by more "
          "than this [m/s^2]", min=0.0, max=50.0),
    Param("init_samples", "int", 50, "samples of specific force averaged for the initial attitude", min=1,
          max=100000),
    Param("init_accel_tolerance", "float", 0.3, "start-up: a sample is quiet when |f| is within this of g "
          "[m/s^2]", min=0.0, max=10.0),
    Param("init_gyro_tolerance", "float", 0.05, "start-up: ... and |gyro| below this [rad/s]", min=0.0, max=10.0),
    Param("init_height_from_feet", "bool", True, "at start-up put the base at the height where the lowest "
          "sole point is on z = 0 (else keep the given initial position)"),
    Param("velocity_gain", "float", 10.0, "pull of the base velocity to the stance-leg kinematics [1/s]",
          min=0.0, max=10000.0),
    Param("slip_velocity_gate", "float", 0.15, "kinematic velocity innovations larger than this are down-weighted "
          "by (gate / |innovation|)^2 (a sliding stance foot, a hard touchdown); 0 = off [m/s]", min=0.0, max=10.0),
    Param("position_gain", "float", 20.0, "pull of the base position to the stance-leg kinematics [1/s]",
          min=0.0, max=10000.0),
    Param("contact_debounce_on", "int", 2, "samples a foot switch must stay closed to count as contact",
          min=1, max=100),
    Param("contact_debounce_off", "int", 2, "samples a foot must stay open to count as lifted", min=1, max=100),
    Param("input_timeout_s", "float", 0.05, "no joint input for this long of the robot's time (the "
          "node's clock: /clock with use_sim_time, else the system clock), seen at two 50 Hz checks in a row -> "
          "state invalid [s]",
          min=0.001, max=10.0),
    Param("max_dt", "float", 0.05, "larger gaps between samples are not integrated over [s]",
          min=0.0001, max=1.0),
    Param("min_com_height", "float", 0.1, "lower bound of the CoM height used for omega [m]", min=0.01, max=1.0),
    Param("odom_decimation", "int", 10, "publish /odom every N published estimates", min=1, max=1000),
    Param("composed_state_rate_hz", "float", 100.0, "in bruce-control (the controller in the same process takes "
          "every estimate) /robot_state is published at this rate of the robot's time, on its multiples; a "
          "stand-alone estimator publishes every estimate [Hz]", min=1.0, max=4000.0),
    Param("sensor_queue_depth", "int", 1, "samples kept per sensor stream while the node is busy (QoS depth): 1 "
          "estimates from the newest after a stall of the machine, a deeper queue works off a backlog of stale "
          "samples first, each a control tick late (real time, 500 Hz: a 3 ms stall cost 8 ticks over 2 ms)",
          min=1, max=1000),
    Param("sensor_qos_reliable", "bool", False,
          "read /joint_states, /imu and /foot_contacts reliably: the sim's lockstep, where every sample counts "
          "(the launcher sets it for the sim). False: best effort, which takes the hardware's best-effort sensor "
          "streams (a reliable one blocked the BEAR bus thread 74 ms once, mid-run) and a reliable writer too"),
    Param("sync_inputs_by_stamp", "bool", False, "pair a joint state with the IMU and foot-switch samples of the "
          "same stamp (held until they arrive, or until the next joint state): the sim stamps the three with its "
          "tick, so its estimates do not depend on the order DDS delivers them in (lockstep is repeatable to the "
          "bit); the launcher sets it for the sim. False: the latest samples (the hardware's sources have their "
          "own clocks)"),
)
