# bruce_planner: generated from bruce_planner.config.PLANNER_PARAMS by scripts/gen_params_yaml.py; edit values here.
bruce_planner:
  ros__parameters:
    cpu_affinity: []  # pin every thread of this process to these CPUs ([] = no pinning)
    sched_fifo_priority: 0  # run every thread of this process under SCHED_FIFO at this priority (0 = the normal scheduler; needs an rtprio limit or CAP_SYS_NICE, else a warning and the normal scheduler)
    lock_memory: false  # mlockall the process's memory at start-up (no page fault in the loop; needs a memlock limit or CAP_IPC_LOCK, else a warning)
    n_steps: 3  # preview steps N_s (the paper: 3 works best)
    w_b: [100.0, 100.0]  # DCM-offset weight W_b (x, y), Table I
    w_l: [1.0, 1.0]  # step weight W_l (x, y), Table I
    w_eta: 0.1  # timing weight w_eta, Table I
    t_nom: 0.22  # nominal step duration T_nom [s]
    t_min: 0.18  # shortest adapted step [s]
    t_max: 0.3  # longest adapted step [s]
    adapt_cutoff: 0.05  # stop adapting when less than this remains of the step [s]
    step_width: 0.14  # nominal step width w (lateral distance of the feet) [m]
    t_min_contact: 0.12  # a touchdown is accepted only after this much of the step (after the swing apex, so that blind walking lands on a higher step instead of pushing into it) [s]
    early_contact_window: 0.12  # ... and only this close to the planned end [s]
    max_overrun: 0.15  # no touchdown this long after the planned end -> fault [s]
    solver: "daqp"  # QP backend
    osqp_eps: 1.0e-06  # OSQP absolute and relative tolerance
    debug_checks: false  # before every solve, compare the QP the fast path wrote with the one built block by block from eq. (5) (DcmStepQP.internal_checks): slow, for development
    max_vx: 0.5  # forward speed limit [m/s]
    max_vx_backward: 0.3  # backward speed limit [m/s]
    max_vy: 0.2  # lateral speed limit [m/s]
    max_wz: 1.0  # yaw-rate limit [rad/s]
    cmd_timeout_s: 0.5  # no /cmd_vel for this long -> the command decays to zero [s]
    cmd_step_delta_vx: 0.05  # largest change of v_x per step [m/s]
    cmd_step_delta_vy: 0.05  # largest change of v_y per step [m/s]
    cmd_step_delta_wz: 0.2  # largest change of the yaw rate per step [rad/s]
    vel_scale: [0.94, 0.98, 1.0]  # velocity calibration: planned = scale * command + offset, per axis (v_x, v_y, w_z); with the planner's model the robot's walk (lipm_drag, foothold_cop_offset) it is close to 1 (the paper's LIPM needs 1.14 / 1.26, offset -0.058)
    vel_offset: [0.003, 0.0, 0.0]  # velocity calibration offset (v_x [m/s], v_y [m/s], w_z [rad/s]); `bruce calibrate` measures both
    replan_rate_hz: 500.0  # replan rate [Hz]
    composed_plan_rate_hz: 100.0  # in bruce-control (the controller in the same process takes every plan) /footstep_plan is published at this rate of the robot's time and at every touchdown; a stand-alone planner publishes every plan [Hz]
    state_timeout_s: 0.05  # RobotState older than this -> no new plan [s]
