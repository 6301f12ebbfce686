"""Parameters of the planner node (paper Table I and section IV)."""

from bruce_common.params import REACH_ORDER, REACH_PARAMS, REALTIME_PARAMS, Ordered, Param, Schema

NODE_NAME = "bruce_planner"

PLANNER_PARAMS = Schema((
    *REALTIME_PARAMS,
    Param("n_steps", "int", 3, "preview steps N_s (the paper: 3 works best)", min=1, max=6),
    Param("w_b", "float_array", [100.0, 100.0], "DCM-offset weight W_b (x, y), Table I", min=0.0, length=2),
    Param("w_l", "float_array", [1.0, 1.0], "step weight W_l (x, y), Table I", min=0.0, length=2),
    Param("w_eta", "float", 0.1, "timing weight w_eta, Table I", min=0.0, max=1e6),
    Param("t_nom", "float", 0.22, "nominal step duration T_nom [s]", min=0.05, max=2.0),
    Param("t_min", "float", 0.18, "shortest adapted step [s]", min=0.02, max=2.0),
    Param("t_max", "float", 0.30, "longest adapted step [s]", min=0.05, max=5.0),
    Param("adapt_cutoff", "float", 0.05, "stop adapting when less than this remains of the step [s]",
          min=0.0, max=1.0),
    Param("step_width", "float", 0.14, "nominal step width w (lateral distance of the feet) [m]", min=0.0,
          max=1.0),
    *REACH_PARAMS,
    Param("t_min_contact", "float", 0.12, "a touchdown is accepted only after this much of the step (after "
          "the swing apex, so that blind walking lands on a higher step instead of pushing into it) [s]",
          min=0.0, max=1.0),
    Param("early_contact_window", "float", 0.12, "... and only this close to the planned end [s]", min=0.0,
          max=1.0),
    Param("max_overrun", "float", 0.15, "no touchdown this long after the planned end -> fault [s]", min=0.0,
          max=5.0),
    Param("solver", "str", "daqp", "QP backend", choices=("daqp", "osqp")),
    Param("osqp_eps", "float", 1e-6, "OSQP absolute and relative tolerance", min=1e-10, max=1e-1),
    Param("debug_checks", "bool", False, "before every solve, compare the QP the fast path wrote with the one built "
          "block by block from eq. (5) (DcmStepQP.internal_checks): slow, for development"),
    Param("max_vx", "float", 0.5, "forward speed limit [m/s]", min=0.0, max=2.0),
    Param("max_vx_backward", "float", 0.3, "backward speed limit [m/s]", min=0.0, max=2.0),
    Param("max_vy", "float", 0.2, "lateral speed limit [m/s]", min=0.0, max=2.0),
    Param("max_wz", "float", 1.0, "yaw-rate limit [rad/s]", min=0.0, max=5.0),
    Param("cmd_timeout_s", "float", 0.5, "no /cmd_vel for this long -> the command decays to zero [s]",
          min=0.01, max=100.0),
    Param("cmd_step_delta_vx", "float", 0.05, "largest change of v_x per step [m/s]", min=0.0, max=2.0),
    Param("cmd_step_delta_vy", "float", 0.05, "largest change of v_y per step [m/s]", min=0.0, max=2.0),
    Param("cmd_step_delta_wz", "float", 0.2, "largest change of the yaw rate per step [rad/s]", min=0.0, max=5.0),
    Param("vel_scale", "float_array", [0.94, 0.98, 1.0], "velocity calibration: planned = scale * command + "
          "offset, per axis (v_x, v_y, w_z); with the planner's model the robot's walk (lipm_drag, "
          "foothold_cop_offset) it is close to 1 (the paper's LIPM needs 1.14 / 1.26, offset -0.058)", min=0.0,
          max=3.0, length=3),
    Param("vel_offset", "float_array", [0.003, 0.0, 0.0], "velocity calibration offset (v_x [m/s], v_y [m/s], "
          "w_z [rad/s]); `bruce calibrate` measures both", min=-1.0, max=1.0, length=3),
    Param("replan_rate_hz", "float", 500.0, "replan rate [Hz]", min=1.0, max=2000.0),
    Param("composed_plan_rate_hz", "float", 100.0, "in bruce-control (the controller in the same process takes "
          "every plan) /footstep_plan is published at this rate of the robot's time and at every touchdown; a "
          "stand-alone planner publishes every plan [Hz]", min=1.0, max=4000.0),
    Param("state_timeout_s", "float", 0.05, "RobotState older than this -> no new plan [s]", min=0.001,
          max=10.0),
), relations=(Ordered(("t_min", "t_nom", "t_max")), REACH_ORDER))
