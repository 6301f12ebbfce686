"""Parameters of the WBC node (paper Table II, section V)."""

from bruce_common.params import (
    CONTROL_RATE,
    FIFO_PRIORITY,
    REACH_ORDER,
    REACH_PARAMS,
    Ordered,
    Param,
    Schema,
    realtime_params,
)

NODE_NAME = "bruce_wbc"


def _v3(name, default, desc, lo=0.0, hi=1e6):
    return Param(name, "float_array", list(default), desc, min=lo, max=hi, length=3)


TASK_GROUP = "tasks"  # the tasks' parameters: tasks.<task>.<gain>
REGULARISATION_GROUP = "regularisation"
# The gains and weight of every task of bruce_wbc.core.TASKS (3-vectors, Table II): the one place their names,
# defaults and meanings are written. Task name -> (gain, default, description), in the order the task's kernel
# (bruce_wbc.kernels) takes them; each is the parameter tasks.<task>.<gain>.
TASK_GAINS = {
    "linear_momentum": (
        ("kp", (1.0, 1.0, 100.0), "linear momentum Kp on the CoM [1/s^2]"),
        ("kd", (5.0, 5.0, 10.0), "linear momentum Kd on the CoM velocity [1/s]"),
        ("w", (1.0, 1.0, 100.0), "linear momentum task weight (x, y, z), Table II")),
    "angular_momentum": (
        ("kd", (10.0, 10.0, 1.0), "angular momentum damping Kd [1/s] (eq. 13)"),
        ("w", (1.0, 1.0, 1.0), "angular momentum task weight")),
    "torso": (
        ("kp", (500.0, 500.0, 200.0), "torso orientation Kp [1/s^2]"),
        ("kd", (25.0, 25.0, 20.0), "torso orientation Kd [1/s]"),
        ("w", (10.0, 10.0, 10.0), "torso orientation task weight")),
    "contact": (
        ("w", (1000.0, 1000.0, 1000.0), "stance contact (zero acceleration) task weight"),),
    "swing": (
        ("kp", (300.0, 300.0, 300.0), "swing ankle position Kp [1/s^2]"),
        ("kd", (30.0, 30.0, 30.0), "swing ankle position Kd [1/s]"),
        ("w", (1000.0, 1000.0, 1000.0), "swing ankle position task weight")),
    "swing_orientation": (
        ("kp", (0.0, 50.0, 300.0), "swing foot orientation Kp (low pitch gain for blind walking)"),
        ("kd", (0.0, 10.0, 50.0), "swing foot orientation Kd"),
        ("w", (0.0, 1.0, 1.0), "swing foot orientation weight (roll unused on a line foot, pitch, yaw)")),
}


def task_gain_names(task: str) -> tuple:
    """The gains of ``task`` in its kernel's order (``("kp", "kd", "w")``)."""
    return tuple(g for g, _default, _desc in TASK_GAINS[task])


WBC_PARAMS = Schema((
    *realtime_params((1,), FIFO_PRIORITY, trace=True),
    *(_v3(f"{TASK_GROUP}.{task}.{gain}", default, desc) for task, gains in TASK_GAINS.items()
      for gain, default, desc in gains),
    Param(f"{REGULARISATION_GROUP}.qdd", "float", 1e-4, "regularisation weight of qdd", min=0.0, max=1.0),
    Param(f"{REGULARISATION_GROUP}.force", "float", 1e-4, "regularisation weight of the contact forces", min=0.0,
          max=1.0),
    Param("cop_w", "float", 0.0, "single stance: weight of the stance foot's centre of pressure at its sole centre "
          "(the LIPM's pivot, the planner's foothold), a soft task on the toe and heel normal forces [1/(N m)^2] "
          "(0 = off: the CoP sits 1.1-1.3 cm behind the foothold; 1e5 pins it, docs/gait.md)", min=0.0, max=1e9),
    Param("friction", "float", 0.5, "friction coefficient of the pyramid (11)", min=0.01, max=2.0),
    Param("f_min", "float", 1.0, "normal force lower bound per stance contact point [N]", min=0.0, max=100.0),
    Param("f_max", "float", 100.0, "normal force upper bound per stance contact point [N]", min=1.0, max=1000.0),
    Param("solver", "str", "daqp", "QP backend", choices=("daqp", "osqp")),
    Param("osqp_eps", "float", 1e-4, "OSQP absolute and relative tolerance", min=1e-10, max=1e-1),
    Param("stand_com_height", "float", 0.36, "CoM height above the feet while standing and walking [m]",
          min=0.2, max=0.45),
    Param("joint_kp", "float", 0.0, "joint PD stiffness sent with the torques (eq. 15) [N m/rad]", min=0.0,
          max=100.0),
    Param("joint_kd", "float", 0.2, "joint PD damping sent with the torques [N m s/rad]", min=0.0, max=10.0),
    Param("stance_damping_reference", "str", "rest", "walking: the velocity the stance joints' damping (joint_kd) "
          "acts around: 'rest' (a drag on the body moving over the stance foot, which also resists a push), "
          "'measured' (their measured velocity: no damping of the walk; vel_scale 1.03 instead of 1.18, the push "
          "grid's sum 110 N s against 122) or 'plan' (the joint velocities that carry the base at the planned "
          "velocity over the foot: damps a deviation from the plan; docs/gait.md)",
          choices=("rest", "measured", "plan")),
    Param("swing_joint_kp", "float", 20.0, "swing-leg joint stiffness around the IK reference (eq. 15) [N m/rad]",
          min=0.0, max=200.0),
    Param("swing_joint_kd", "float", 0.5, "swing-leg joint damping around the IK velocity reference [N m s/rad]",
          min=0.0, max=20.0),
    Param("swing_apex_height", "float", 0.035, "swing apex above the lift-off height [m]", min=0.0, max=0.2),
    Param("swing_apex_time", "float", 0.09, "time of the swing apex after lift-off [s]", min=0.01, max=1.0),
    Param("swing_landing_offset", "float", 0.0, "landing target relative to the stance foot height [m]",
          min=-0.05, max=0.05),
    Param("swing_landing_speed", "float", 0.25, "downward speed of the ankle reference at the landing height at T* "
          "(0 = at rest, which lands early by up to 40 ms on a ground a few mm higher than estimated) [m/s]",
          min=0.0, max=2.0),
    Param("swing_late_descent_speed", "float", 1.0, "descent speed when contact is late (at least the landing "
          "speed), until the foot's contact sensor reports the ground: a 2 cm step down is found in 20 ms, not 80 "
          "[m/s]", min=0.0, max=2.0),
    Param("swing_late_descent_accel", "float", 20.0, "past T* the descent speeds up from the landing speed to "
          "the late descent speed at this acceleration (0 = at once; a reference velocity step kicks the foot into "
          "the ground a few ms late and bounces it) [m/s^2]", min=0.0, max=1000.0),
    # modes and safety
    Param("model_file", "str", "", "MJCF the controller's model is built from ('' = the nominal "
          "bruce_description model; e.g. the identified model from `bruce sysid`)"),
    Param("lipm_feedforward", "float", 1.0, "walking: feed-forward horizontal CoM acceleration "
          "k omega^2 (c - p_stance) of the LIPM the planner assumes (0 = off)", min=0.0, max=2.0),
    Param("heading_error_max", "float", 0.3, "the walking heading reference stays within this of the "
          "measured heading [rad]", min=0.0, max=3.2),
    CONTROL_RATE,  # a tick longer than one control period counts as a deadline miss
    Param("auto_stand", "bool", True, "request STANDING as soon as the estimate is valid (else wait for a "
          "SetMode request)"),
    Param("shutdown_ack_timeout_s", "float", 0.5, "on shutdown, wait this long for the last (damping) command "
          "to be acknowledged [s]", min=0.0, max=5.0),
    Param("state_timeout_s", "float", 0.05, "no RobotState for this long of the robot's time (the node's clock: "
          "/clock with use_sim_time, else the system clock), seen at two 50 Hz checks in a row -> FAULT [s]",
          min=0.001, max=10.0),
    Param("status_rate_hz", "float", 20.0, "/controller_status rate [Hz] (and at every mode change)", min=0.1,
          max=1000.0),
    Param("plan_timeout_s", "float", 0.05, "no FootstepPlan for this long while walking -> FAULT [s]", min=0.001,
          max=10.0),
    Param("first_plan_timeout_s", "float", 0.5, "WALKING requested and no FootstepPlan for this long (the "
          "robot stands on both feet meanwhile): back to STANDING [s]", min=0.001, max=10.0),
    Param("fall_tilt", "float", 0.7854, "torso tilt beyond this -> FALLEN [rad] (the vendor: 45 deg)", min=0.1,
          max=3.0),
    Param("rearm_tilt", "float", 0.35, "a STANDING request re-arms only below this tilt [rad]", min=0.0, max=3.0),
    Param("no_contact_timeout", "float", 0.5, "no foot contact for this long -> FALLEN [s]", min=0.01, max=10.0),
    Param("qp_fail_ticks", "int", 5, "QP failures in a row (previous torques held) before FAULT", min=0, max=1000),
    Param("idle_kp", "float", 60.0, "IDLE: joint stiffness holding the stand posture (the BEAR start-up position "
          "gain) [N m/rad]", min=0.0, max=500.0),
    Param("idle_kd", "float", 1.0, "IDLE: joint damping holding the stand posture [N m s/rad]", min=0.0, max=20.0),
    *REACH_PARAMS,  # the stopping step stays within the legs' reach
    Param("stop_adapt_cutoff_s", "float", 0.05, "stopping without a plan: the capture step's foothold is no longer "
          "moved in the last this of the step [s]", min=0.0, max=1.0),
    Param("stop_capture_margin", "float", 0.03, "stopping without a plan: stand only once the DCM lies this far "
          "inside the support polygon of both feet, else take another capture step; the capture step also lands "
          "the swing foot this far beyond the DCM sideways [m]", min=0.0, max=0.1),
    Param("stop_max_steps", "int", 3, "stopping without a plan: capture steps taken at most after the current "
          "one, before standing whatever the DCM", min=0, max=10),
    Param("stop_step_duration_s", "float", 0.2, "stopping without a plan: the duration of each further capture "
          "step [s]", min=0.05, max=1.0),
    Param("stand_dcm_margin", "float", 0.02, "STANDING after a walk holds the CoM above the DCM, brought this far "
          "inside the support polygon [m]", min=0.0, max=0.1),
    Param("stop_timeout_s", "float", 0.15, "footstep plan stale while walking: the last step must end this long "
          "after its planned end, else FAULT [s]", min=0.0, max=5.0),
    Param("damping_kd", "float", 1.0, "joint damping commanded in DAMPING/FALLEN/FAULT [N m s/rad]", min=0.0,
          max=20.0),
), relations=(Ordered(("f_min", "f_max")), Ordered(("rearm_tilt", "fall_tilt"), strict=True), REACH_ORDER))
