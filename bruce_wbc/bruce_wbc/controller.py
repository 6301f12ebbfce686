"""The one control tick of the whole-body controller (no rclpy).

``Controller.tick(state) -> ControlOutput``: the mode machine, the standing and
walking references, the QP (eq. 8), the swing-leg IK compensation (eq. 15) and
the actuator command (q_ref, dq_ref, tau_ff, kp, kd, mode). The WBC node and the
in-process runner both call it; the node only converts messages.

Modes (bruce_wbc.modes): IDLE holds the stand posture with joint PD (the robot
on its stand); STANDING balances with the whole-body QP on both feet; WALKING
follows the latest footstep plan (``set_plan``): stance and swing from the plan,
the swing ankle on a regenerated trajectory to the planned foothold, the swing
leg's joints PD-held around their IK solution. DAMPING, FALLEN and FAULT command
damping. If the plan goes stale while walking, the controller finishes the
current step on its own capture step (the foot lands where the DCM will be) and
stands on both feet (the stopping fallback); only if that step does not end in
time does it FAULT.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from bruce_common.params import ParamValues
from bruce_common.qp import SOLVED
from bruce_description import model as desc
from bruce_description.joint_command import MODE_DAMPING, MODE_DIRECT_FORCE, ActuatorCommand
from bruce_description.state import RobotStateData, well_formed

from . import modes, support
from .core import WbcReference, WholeBodyController, yaw_matrix
from .ik import LegIK
from .walking import SIDE, WalkingReference

LEGS = desc.LEG_JOINTS  # leg joints in JOINT_NAMES order


@dataclass
class ControlOutput:
    command: ActuatorCommand
    mode: int  # controller mode after this tick (ControllerStatus.MODE_*)
    mode_changed: bool
    reason: str
    qp_status: int  # SOLVED (1) = solved, 0 = no QP this tick (not balancing)
    qp_us: float
    tick_us: float  # this tick: model update + QP + swing trajectory + IK + command
    swing_err: float | None  # |ankle reference - ankle| of the swing foot [m], walking only


class Controller:
    def __init__(self, p: ParamValues, robot: desc.RobotModel | None = None):
        self.p = p
        self.core = WholeBodyController(p, robot)
        self.robot = self.core.robot
        self.machine = modes.ModeMachine(p)
        self.walking_ref = WalkingReference(p, self.core.sole_to_ankle, self.core.robot_foot_offset)
        self.ik = LegIK(self.core.model, self.core.ankle_ids, self.core.robot_foot_offset)
        n = desc.N_JOINTS
        self._idle = ActuatorCommand(MODE_DIRECT_FORCE, self.robot.stand_joint_positions, np.zeros(n), np.zeros(n),
                                     np.full(n, p.idle_kp), np.full(n, p.idle_kd))
        self._kp = np.full(n, p.joint_kp)
        self._kd = np.full(n, p.joint_kd)
        self._zeros = np.zeros(n)
        self.stand_ref: WbcReference | None = None
        self.last_tau = np.zeros(n)
        self.last_forces = np.zeros((4, 3))
        self.plan = None
        self.plan_time = -math.inf  # state time of the latest usable plan
        self.walk_start = -math.inf
        self.touchdown_seen = False
        self.swing_cmd = None  # (side, q_leg, dq_leg) of the swing leg's IK compensation
        self.swing_err: float | None = None
        self.stopping = False  # the plan went stale while walking: finishing the step on the last plan
        self.stance_dq_ref = None  # (side, the stance leg's damping reference) with stance_damping_reference 'plan'
        self._stop_target_set = False
        self.stop_steps = 0  # capture steps the controller took on its own while stopping
        self._stop_start = -math.inf  # when the plan was found stale
        self.sole_ids = {sd: self.robot.frame_id(desc.SOLE_FRAMES[sd]) for sd in desc.SIDES}
        self._stand_at_dcm = False  # the next standing reference holds the CoM above the DCM (after a walk)
        self.qp_failures = 0
        self.rejected_states = 0  # estimates marked valid with NaN/inf or the wrong sizes
        self.rejected_plans = 0  # usable plans with NaN/inf, no foothold or the wrong sizes
        self.qp_status = 0
        self.qp_us = 0.0
        self.cpu_us = 0.0
        self.warm_up()

    def warm_up(self) -> None:
        """One standing and one walking solve and an IK solve on the stand pose, so that the compiled
        kernels are loaded (or compiled) now, with the array types of the real ticks, not at the first tick.
        Leaves no state behind (the QP's warm start only)."""
        core, robot = self.core, self.robot
        qpos = robot.stand_qpos
        w, x, y, z = qpos[3:7]
        rot = desc.quat_to_matrix_wxyz(np.array([w, x, y, z]))
        core.set_state(qpos[0:3], rot, np.zeros(3), np.zeros(3), qpos[7:], np.zeros(desc.N_JOINTS))
        ref = self._standing_reference(0.0)
        core.solve(ref)
        p = core.pos_ankle["r"] + np.array([0.0, 0.0, 0.02])
        ref.stance = {"l": True, "r": False}
        ref.swing_pos = {"r": (p, np.zeros(3), np.zeros(3))}
        ref.swing_yaw = {"r": 0.0}
        ref.com_pos = np.array([math.nan, math.nan, ref.com_pos[2]])
        ref.com_acc_ff = np.zeros(3)
        core.solve(ref)
        self.ik.solve(core.q, core.v, "r", p, np.zeros(3), 0.0)
        self.ik.reset()
        well_formed(RobotStateData())  # the state check's kernel, with the arrays of a state estimate

    # inputs besides the state ------------------------------------------------
    @property
    def mode(self) -> int:
        return self.machine.mode

    @property
    def reason(self) -> str:
        return self.machine.reason

    def request(self, mode: int) -> tuple[bool, str]:
        return self.machine.request(mode)

    def fault(self, reason: str) -> int:
        """An external watchdog's verdict (e.g. the node's state watchdog)."""
        return self.machine.fault(reason)

    def set_plan(self, plan, t_plan: float) -> None:
        """The latest footstep plan (bruce_planner.core.Plan), computed from the state of time ``t_plan``."""
        if not plan.usable:
            return  # a planner fault: the plan is not followed and goes stale
        if not self._plan_ok(plan):
            self.rejected_plans += 1  # not followed either: it goes stale, and the stale-plan handling stops the walk
            return
        self.plan = plan
        self.plan_time = t_plan
        self.touchdown_seen = self.touchdown_seen or plan.touchdown

    @staticmethod
    def _plan_ok(plan) -> bool:
        """A plan the swing and the capture step can follow: a stance side, at least one foothold, every number
        finite (a NaN or inf makes the sum non-finite), a positive duration and rate (a broken or foreign
        /footstep_plan publisher)."""
        try:
            fh, sf, cmd = plan.footholds, plan.stance_foot, plan.command
            sized = (plan.stance in SIDE and fh.ndim == 2 and fh.shape[0] >= 1 and fh.shape[1] == 3
                     and sf.shape == (3,) and cmd.shape == (3,))
            total = float(fh.sum()) + float(sf.sum()) + float(cmd.sum()) + float(plan.phase_start) \
                + float(plan.duration) + float(plan.omega)
        except (AttributeError, TypeError, ValueError):
            return False
        return sized and math.isfinite(total) and plan.duration > 0.0 and plan.omega > 0.0

    # the tick -----------------------------------------------------------------
    def tick(self, s) -> ControlOutput:
        """One command from one state estimate ``s`` (bruce_description.state.RobotStateData or the
        estimator's output), stamped with the state's time."""
        t0 = time.perf_counter()
        c0 = time.thread_time()
        m, p = self.machine, self.p
        t = s.time
        mode_before = m.mode
        valid = s.valid and well_formed(s)
        if s.valid and not valid:
            self.rejected_states += 1
        if p.auto_stand and mode_before == modes.IDLE and valid:
            m.request(modes.STANDING)
        qp_ok = True
        self.qp_status, self.qp_us, self.swing_err = 0, 0.0, None
        self.swing_cmd = None
        balancing = valid and mode_before in (modes.STANDING, modes.WALKING)
        plan_age = t - max(self.plan_time, self.walk_start)
        # before the first plan of a walk the robot still stands on both feet: the planner (told by our status)
        # gets first_plan_timeout_s to start, then every plan must follow the last within plan_timeout_s
        timeout = p.plan_timeout_s if self.plan_time >= self.walk_start else p.first_plan_timeout_s
        if mode_before == modes.WALKING and plan_age > timeout and not self.stopping:
            self.stopping = True  # finish this step on a capture step, then stand
            self._stop_target_set = False
            self.stop_steps = 0
            self._stop_start = t
            if self.plan is not None:
                self.plan = dataclasses.replace(self.plan)  # our copy: the capture step changes its foothold
            m.request(modes.STANDING)
            m.reason = "footstep plan stale: finishing the step, then standing"
        if balancing:
            core = self.core
            core.set_state(s.base_pos, s.base_rot, s.base_linvel, s.base_angvel, s.q, s.dq)
            heading = s.heading
            if self.stand_ref is None:
                self.stand_ref = self._standing_reference(heading, s.dcm if self._stand_at_dcm else None)
                self._stand_at_dcm = False
            ref = self.stand_ref
            if mode_before == modes.WALKING and self.plan is not None and self.plan_time >= self.walk_start:
                if self.stopping:
                    self._capture_step(s, t)
                ref = self._walking_reference(t, heading, s.contact)
            out = core.solve(ref)
            self.qp_us, self.qp_status = out.solve_time_us, out.status
            qp_ok = out.status == SOLVED
            if qp_ok:
                self.last_tau = out.tau
                self.last_forces = out.forces  # (4, 3) toe/heel, left then right: for diagnostics
            else:
                self.qp_failures += 1
        touchdown = self.touchdown_seen or (self.stopping and self._fallback_touchdown(s, t))
        if touchdown and self.stopping and balancing and self.plan is not None and not self._captured(s) \
                and self.stop_steps < p.stop_max_steps:
            self._start_capture_step(s, t)  # the DCM is not inside the feet yet: one more step, then look again
            touchdown = False
        cv = s.com_vel
        mode = m.step(modes.Inputs(
            time=t, state_valid=valid, state_age=0.0, tilt=s.tilt if valid else 0.0,
            any_contact=s.contact["l"] or s.contact["r"],
            com_speed=math.hypot(float(cv[0]), float(cv[1])) if valid else 0.0,
            # the controller's own stale-plan handling (stopping, or the first plan's grace) comes first
            plan_age=-math.inf if self.stopping or self.plan_time < self.walk_start else plan_age, qp_ok=qp_ok,
            touchdown=touchdown,
            stop_overrun=self.stopping and self._stop_overrun(t)))
        self.touchdown_seen = False
        changed = mode != mode_before
        if changed and s.valid and not valid:
            m.reason = "state estimate with NaN/inf or the wrong sizes"
        if changed:
            if mode == modes.STANDING:
                self.stand_ref = None  # a new standing reference from the next state
                self._stand_at_dcm = mode_before == modes.WALKING  # stop where the DCM says the CoM comes to rest
                if self.stopping:
                    extra = f", after {self.stop_steps} more capture step(s)" if self.stop_steps else ""
                    m.reason = f"standing: the footstep plan went stale while walking (stopped on both feet{extra})"
            if mode == modes.WALKING:
                self.walk_start = t
                self.plan = None
                self.walking_ref.reset()
                self.ik.reset()
            if mode != modes.WALKING:
                self.stopping = False
        cmd = self._command(mode, s, t)
        self.cpu_us = (time.thread_time() - c0) * 1e6
        return ControlOutput(cmd, mode, changed, m.reason, self.qp_status, self.qp_us,
                             (time.perf_counter() - t0) * 1e6, self.swing_err)

    # references ------------------------------------------------------------------
    def _standing_reference(self, heading: float, dcm=None) -> WbcReference:
        """Both feet; the CoM above the middle of the contact points or, after a walk (``dcm`` given), above the
        DCM brought ``stand_dcm_margin`` inside the support polygon: where the CoM comes to rest with the CoP at the
        DCM, so that stopping takes no CoP excursion (an off-centre DCM near the polygon's edge has none left)."""
        pts = self._contact_points()
        feet = pts.mean(axis=0)
        if dcm is not None:
            feet[0:2] = support.inset_point(dcm, support.convex_hull(pts), self.p.stand_dcm_margin)
        return WbcReference(np.array([feet[0], feet[1], feet[2] + self.p.stand_com_height]), np.zeros(3),
                            yaw_matrix(heading), {"l": True, "r": True})

    def _walking_reference(self, t: float, heading: float, contact: dict | None = None) -> WbcReference:
        core, plan = self.core, self.plan
        cmd = plan.command
        c, s = math.cos(heading), math.sin(heading)
        vx, vy = float(cmd[0]), float(cmd[1])
        v_cmd = (c * vx - s * vy, s * vx + c * vy)
        ref = self.walking_ref.reference(t, plan, core.pos_ankle, core.rot_ankle, heading, v_cmd, float(cmd[2]),
                                         core.com, contact)
        self.stance_dq_ref = None
        if self.p.stance_damping_reference == "plan":
            stance = next(side for side, on in ref.stance.items() if on)
            self.stance_dq_ref = (stance, self.ik.stance_velocity(core.q, stance, np.array([v_cmd[0], v_cmd[1], 0.0]),
                                                                  heading))
        for side, (p_ref, v_ref, _a) in ref.swing_pos.items():  # IK compensation (15)
            q_leg, dq_leg = self.ik.solve(core.q, core.v, side, p_ref, v_ref, ref.swing_yaw.get(side, heading),
                                          ref.swing_yaw_rate.get(side, (0.0, 0.0))[0])
            self.swing_cmd = (side, q_leg, dq_leg)
            d = p_ref - core.pos_ankle[side]
            self.swing_err = math.sqrt(float(d.dot(d)))
        return ref

    def _capture_step(self, s, t: float) -> None:
        """The stopping fallback's foothold: the swing foot's pivot (its sole centre at foothold_cop_offset 0) where
        the DCM will be at the step's planned end
        (LIPM about the stance foot, eq. 4: xi(T) = p0 + (xi - p0) e^(omega (T - t))), moved stop_capture_margin
        further out sideways, so that the DCM lands inside the two feet, not on the new foot's edge (a line foot has
        no width); inside the legs' reach on the swing side, with a zero velocity command. No longer moved in the
        last stop_adapt_cutoff_s of the step."""
        plan, p = self.plan, self.p
        t_end = plan.phase_start + plan.duration
        if t_end - t < p.stop_adapt_cutoff_s and self._stop_target_set:
            return
        p0 = plan.stance_foot
        grow = math.exp(float(plan.omega) * max(t_end - t, 0.0))  # the plan's rate, with its DCM (lipm_drag)
        xi = self.walking_ref.lipm.dcm(s.com_pos, s.dcm, s.omega, s.heading)
        cx = float(p0[0]) + (float(xi[0]) - float(p0[0])) * grow
        cy = float(p0[1]) + (float(xi[1]) - float(p0[1])) * grow
        h = s.heading  # the step's frame
        c, sn = math.cos(h), math.sin(h)
        dx, dy = c * (cx - p0[0]) + sn * (cy - p0[1]), -sn * (cx - p0[0]) + c * (cy - p0[1])
        lim = p.step_length_max
        dx = min(lim, max(-lim, dx))
        side = 1.0 if SIDE[plan.stance] == "r" else -1.0  # the swing foot's side (left of a right stance: +y)
        dy = side * min(p.step_width_max, max(p.step_width_min, side * dy + p.stop_capture_margin))
        fh = np.array(plan.footholds, dtype=float)
        fh[0, 0], fh[0, 1] = p0[0] + c * dx - sn * dy, p0[1] + sn * dx + c * dy
        plan.footholds = fh
        plan.command = np.zeros(3)
        self._stop_target_set = True

    def _captured(self, s) -> bool:
        """The DCM lies stop_capture_margin inside the support polygon of both feet (the contact points of the
        model updated this tick): the CoP has room to stop the CoM, and the robot can stand."""
        hull = support.convex_hull(self._contact_points())
        return support.signed_distance(s.dcm, hull) >= self.p.stop_capture_margin

    def _contact_points(self) -> np.ndarray:
        """(4, 3) toe and heel points of both feet, world frame, from the model as set this tick."""
        return np.array([self.core.data.oMf[f].translation for f in self.core.contact_ids])

    def _start_capture_step(self, s, t: float) -> None:
        """One more step of the stopping fallback, on the controller's own plan: the foot that just landed is the
        stance foot, the other one swings to the capture foothold (``_capture_step``) in stop_step_duration_s."""
        plan = self.plan
        landed = "r" if SIDE[plan.stance] == "l" else "l"
        # the new stance point is the landed foot's pivot, as the planner measures it
        oMf, j = self.core.data.oMf, 0 if landed == "l" else 2  # contact ids: l toe, l heel, r toe, r heel
        yaw = desc.foot_yaw(oMf[self.core.contact_ids[j]].translation, oMf[self.core.contact_ids[j + 1]].translation)
        sole = desc.sole_pivot(oMf[self.sole_ids[landed]].translation, yaw, self.p.foothold_cop_offset)
        self.plan = dataclasses.replace(
            plan, stance=next(k for k, v in SIDE.items() if v == landed), phase_start=t, elapsed=0.0,
            duration=self.p.stop_step_duration_s, stance_foot=sole, footholds=np.array(plan.footholds, dtype=float),
            touchdown=False, command=np.zeros(3))
        self.stop_steps += 1
        self._stop_target_set = False
        self._capture_step(s, t)

    def _fallback_touchdown(self, s, t: float) -> bool:
        """Without a planner: the step on the last plan ends when the swing foot touches after its apex."""
        plan = self.plan
        if plan is None:
            return True  # nothing to finish
        swing = "r" if SIDE[plan.stance] == "l" else "l"
        return bool(s.contact[swing]) and t - plan.phase_start >= self.p.swing_apex_time

    def _stop_overrun(self, t: float) -> bool:
        plan = self.plan
        end = (plan.phase_start + plan.duration) if plan is not None else self._stop_start  # no step to finish
        return t > end + self.p.stop_timeout_s

    # the command -------------------------------------------------------------------
    def _command(self, mode: int, s, t: float) -> ActuatorCommand:
        if mode == modes.IDLE:
            cmd = self._idle
            return ActuatorCommand(cmd.mode, cmd.q_ref, cmd.dq_ref, cmd.tau_ff, cmd.kp, cmd.kd, stamp=t)
        if mode in (modes.STANDING, modes.WALKING):
            q_ref = np.array(s.q, dtype=float)
            tau = self.last_tau.clip(-desc.TORQUE_LIMIT, desc.TORQUE_LIMIT)  # (np.clip's wrapper costs 1 us more)
            if mode == modes.WALKING and self.swing_cmd is not None:
                side, q_leg, dq_leg = self.swing_cmd
                leg = LEGS[side]
                # the stance joints damped around rest (a drag on the body moving over the stance foot, which the
                # QP does not know of, but which also resists a push), their measured velocity (no drag) or the
                # velocity of the planned walk (stance_damping_reference)
                how = self.p.stance_damping_reference
                dq_ref = np.array(s.dq, dtype=float) if how == "measured" else np.zeros(desc.N_JOINTS)
                if how == "plan" and self.stance_dq_ref is not None:
                    st_side, st_dq = self.stance_dq_ref
                    dq_ref[LEGS[st_side]] = st_dq
                kp, kd = self._kp.copy(), self._kd.copy()
                q_ref[leg], dq_ref[leg] = q_leg, dq_leg
                kp[leg], kd[leg] = self.p.swing_joint_kp, self.p.swing_joint_kd
                return ActuatorCommand(MODE_DIRECT_FORCE, q_ref, dq_ref, tau, kp, kd, stamp=t)
            return ActuatorCommand(MODE_DIRECT_FORCE, q_ref, self._zeros, tau, self._kp, self._kd, stamp=t)
        return ActuatorCommand(MODE_DAMPING, self._zeros, self._zeros, self._zeros, self._zeros,
                               np.full(desc.N_JOINTS, self.p.damping_kd), stamp=t)
