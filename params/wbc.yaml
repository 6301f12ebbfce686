# bruce_wbc: generated from bruce_wbc.config.WBC_PARAMS by scripts/gen_params_yaml.py; edit values here.
bruce_wbc:
  ros__parameters:
    cpu_affinity: [1]  # pin every thread of this process to these CPUs ([] = no pinning)
    sched_fifo_priority: 50  # run every thread of this process under SCHED_FIFO at this priority (0 = the normal scheduler; needs an rtprio limit or CAP_SYS_NICE, else a warning and the normal scheduler)
    lock_memory: false  # mlockall the process's memory at start-up (no page fault in the loop; needs a memlock limit or CAP_IPC_LOCK, else a warning)
    trace_file: ""  # write a wall-clock trace of the control loop's events to this .npz at shutdown ('' = off; read by scripts/trace_latency.py)
    tasks:
      linear_momentum:
        kp: [1.0, 1.0, 100.0]  # linear momentum Kp on the CoM [1/s^2]
        kd: [5.0, 5.0, 10.0]  # linear momentum Kd on the CoM velocity [1/s]
        w: [1.0, 1.0, 100.0]  # linear momentum task weight (x, y, z), Table II
      angular_momentum:
        kd: [10.0, 10.0, 1.0]  # angular momentum damping Kd [1/s] (eq. 13)
        w: [1.0, 1.0, 1.0]  # angular momentum task weight
      torso:
        kp: [500.0, 500.0, 200.0]  # torso orientation Kp [1/s^2]
        kd: [25.0, 25.0, 20.0]  # torso orientation Kd [1/s]
        w: [10.0, 10.0, 10.0]  # torso orientation task weight
      contact:
        w: [1000.0, 1000.0, 1000.0]  # stance contact (zero acceleration) task weight
      swing:
        kp: [300.0, 300.0, 300.0]  # swing ankle position Kp [1/s^2]
        kd: [30.0, 30.0, 30.0]  # swing ankle position Kd [1/s]
        w: [1000.0, 1000.0, 1000.0]  # swing ankle position task weight
      swing_orientation:
        kp: [0.0, 50.0, 300.0]  # swing foot orientation Kp (low pitch gain for blind walking)
        kd: [0.0, 10.0, 50.0]  # swing foot orientation Kd
        w: [0.0, 1.0, 1.0]  # swing foot orientation weight (roll unused on a line foot, pitch, yaw)
    regularisation:
      qdd: 0.0001  # regularisation weight of qdd
      force: 0.0001  # regularisation weight of the contact forces
    cop_w: 0.0  # single stance: weight of the stance foot's centre of pressure at its sole centre (the LIPM's pivot, the planner's foothold), a soft task on the toe and heel normal forces [1/(N m)^2] (0 = off: the CoP sits 1.1-1.3 cm behind the foothold; 1e5 pins it, docs/gait.md)
    friction: 0.5  # friction coefficient of the pyramid (11)
    f_min: 1.0  # normal force lower bound per stance contact point [N]
    f_max: 100.0  # normal force upper bound per stance contact point [N]
    solver: "daqp"  # QP backend
    osqp_eps: 0.0001  # OSQP absolute and relative tolerance
    stand_com_height: 0.36  # CoM height above the feet while standing and walking [m]
    joint_kp: 0.0  # joint PD stiffness sent with the torques (eq. 15) [N m/rad]
    joint_kd: 0.2  # joint PD damping sent with the torques [N m s/rad]
    stance_damping_reference: "rest"  # walking: the velocity the stance joints' damping (joint_kd) acts around: 'rest' (a drag on the body moving over the stance foot, which also resists a push), 'measured' (their measured velocity: no damping of the walk; vel_scale 1.03 instead of 1.18, the push grid's sum 110 N s against 122) or 'plan' (the joint velocities that carry the base at the planned velocity over the foot: damps a deviation from the plan; docs/gait.md)
    swing_joint_kp: 20.0  # swing-leg joint stiffness around the IK reference (eq. 15) [N m/rad]
    swing_joint_kd: 0.5  # swing-leg joint damping around the IK velocity reference [N m s/rad]
    swing_apex_height: 0.035  # swing apex above the lift-off height [m]
    swing_apex_time: 0.09  # time of the swing apex after lift-off [s]
    swing_landing_offset: 0.0  # landing target relative to the stance foot height [m]
    swing_landing_speed: 0.25  # downward speed of the ankle reference at the landing height at T* (0 = at rest, which lands early by up to 40 ms on a ground a few mm higher than estimated) [m/s]
    swing_late_descent_speed: 1.0  # descent speed when contact is late (at least the landing speed), until the foot's contact sensor reports the ground: a 2 cm step down is found in 20 ms, not 80 [m/s]
    swing_late_descent_accel: 20.0  # past T* the descent speeds up from the landing speed to the late descent speed at this acceleration (0 = at once; a reference velocity step kicks the foot into the ground a few ms late and bounces it) [m/s^2]
    model_file: ""  # MJCF the controller's model is built from ('' = the nominal bruce_description model; e.g. the identified model from `bruce sysid`)
    lipm_feedforward: 1.0  # walking: feed-forward horizontal CoM acceleration k omega^2 (c - p_stance) of the LIPM the planner assumes (0 = off)
    heading_error_max: 0.3  # the walking heading reference stays within this of the measured heading [rad]
    auto_stand: true  # request STANDING as soon as the estimate is valid (else wait for a SetMode request)
    shutdown_ack_timeout_s: 0.5  # on shutdown, wait this long for the last (damping) command to be acknowledged [s]
    state_timeout_s: 0.05  # no RobotState for this long of the robot's time (the node's clock: /clock with use_sim_time, else the system clock), seen at two 50 Hz checks in a row -> FAULT [s]
    status_rate_hz: 20.0  # /controller_status rate [Hz] (and at every mode change)
    plan_timeout_s: 0.05  # no FootstepPlan for this long while walking -> FAULT [s]
    first_plan_timeout_s: 0.5  # WALKING requested and no FootstepPlan for this long (the robot stands on both feet meanwhile): back to STANDING [s]
    fall_tilt: 0.7854  # torso tilt beyond this -> FALLEN [rad] (the vendor: 45 deg)
    rearm_tilt: 0.35  # a STANDING request re-arms only below this tilt [rad]
    no_contact_timeout: 0.5  # no foot contact for this long -> FALLEN [s]
    qp_fail_ticks: 5  # QP failures in a row (previous torques held) before FAULT
    idle_kp: 60.0  # IDLE: joint stiffness holding the stand posture (the BEAR start-up position gain) [N m/rad]
    idle_kd: 1.0  # IDLE: joint damping holding the stand posture [N m s/rad]
    stop_adapt_cutoff_s: 0.05  # stopping without a plan: the capture step's foothold is no longer moved in the last this of the step [s]
    stop_capture_margin: 0.03  # stopping without a plan: stand only once the DCM lies this far inside the support polygon of both feet, else take another capture step; the capture step also lands the swing foot this far beyond the DCM sideways [m]
    stop_max_steps: 3  # stopping without a plan: capture steps taken at most after the current one, before standing whatever the DCM
    stop_step_duration_s: 0.2  # stopping without a plan: the duration of each further capture step [s]
    stand_dcm_margin: 0.02  # STANDING after a walk holds the CoM above the DCM, brought this far inside the support polygon [m]
    stop_timeout_s: 0.15  # footstep plan stale while walking: the last step must end this long after its planned end, else FAULT [s]
    damping_kd: 1.0  # joint damping commanded in DAMPING/FALLEN/FAULT [N m s/rad]
