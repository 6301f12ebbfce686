"""Weighted-QP inverse-dynamics whole-body controller (paper V, eq. 7-13). No rclpy.

Decision vector x = [qdd (nv = 16), f (3 per contact point: left toe, left heel,
right toe, right heel)] = 28 values.

    min  sum_i || J_i qdd + dJ_i v - a_i^des ||^2_{W_i} + ||f||^2_{W_f} + ||qdd||^2_{W_qdd}     (8a)
    s.t. S_f (H qdd + C v + G - sum_j J_cj^T f_j) = 0                                           (8b)
         friction pyramid and normal-force bounds per contact point                           (11)

Tasks (Table II): linear momentum (CoM height tracked with high priority,
horizontal velocity loosely), angular momentum damped to zero (13), torso
orientation (all three angles, SO(3) log), stance contact (zero contact
acceleration as a soft task, 12), swing ankle position and swing foot pitch
and yaw. Task activation by weights, contact bounds to zero on a swing foot
(V-F). Torques (10): tau = S_a (H qdd + C v + G - sum J_c^T f), clamped to the
actuator limit. Dynamics, Jacobians and drifts come from Pinocchio.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from bruce_description import model as desc
from bruce_planner.qp import SOLVED, make_backend

GRAVITY = 9.81
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
CONTACTS = (("l", "toe"), ("l", "heel"), ("r", "toe"), ("r", "heel"))


@dataclass
class WbcReference:
    """What the tasks track this tick (world frame)."""

    com_pos: np.ndarray  # (3,) CoM reference (x, y used with the horizontal Kp; z = height)
    com_vel: np.ndarray  # (3,)
    torso_rot: np.ndarray  # (3, 3)
    stance: dict  # {"l": bool, "r": bool}: feet in stance (contact task active, forces allowed)
    swing_pos: dict = field(default_factory=dict)  # side -> (p, v, a) ankle references
    swing_yaw: dict = field(default_factory=dict)  # side -> yaw of the swing foot [rad]
    com_acc_ff: np.ndarray | None = None  # (3,) feed-forward CoM acceleration (walking: the LIPM's) [m/s^2]


@dataclass
class WbcOutput:
    tau: np.ndarray
    qdd: np.ndarray
    forces: np.ndarray  # (4, 3)
    status: int
    solve_time_us: float
    floating_base_residual: float


def _diag3(values) -> np.ndarray:
    return np.asarray(values, dtype=float).reshape(3)


class WholeBodyController:
    def __init__(self, params: dict, robot: desc.RobotModel | None = None):
        self.p = params
        self.robot = robot or desc.model_from_param(params.get("model_file", ""))
        self.model = self.robot.pin_model
        self.data = self.model.createData()
        self.nv = self.model.nv
        self.nf = 3 * len(CONTACTS)
        self.n = self.nv + self.nf
        self.contact_ids = [self.robot.frame_id(f"{tag}_{side}") for side, tag in CONTACTS]
        self.ankle_ids = {s: self.robot.frame_id(desc.ANKLE_FRAMES[s]) for s in desc.SIDES}
        self.base_id = self.robot.frame_id(desc.BASE_BODY)
        self.mass = float(pin.computeTotalMass(self.model))
        # constraint rows: 6 floating-base equalities + 5 per contact point
        self.m = 6 + 5 * len(CONTACTS)
        a_pattern = np.zeros((self.m, self.n), dtype=bool)
        a_pattern[0:6, :] = True
        for j in range(len(CONTACTS)):
            r, c = 6 + 5 * j, self.nv + 3 * j
            a_pattern[r:r + 2, c] = a_pattern[r:r + 2, c + 2] = True
            a_pattern[r + 2:r + 4, c + 1] = a_pattern[r + 2:r + 4, c + 2] = True
            a_pattern[r + 4, c + 2] = True
        self.A = np.zeros((self.m, self.n))
        self.lo = np.zeros(self.m)
        self.hi = np.zeros(self.m)
        mu = params["friction"]
        for j in range(len(CONTACTS)):
            r, c = 6 + 5 * j, self.nv + 3 * j
            self.A[r, c], self.A[r, c + 2] = 1.0, -mu  # fx - mu fz <= 0
            self.A[r + 1, c], self.A[r + 1, c + 2] = 1.0, mu  # fx + mu fz >= 0
            self.A[r + 2, c + 1], self.A[r + 2, c + 2] = 1.0, -mu
            self.A[r + 3, c + 1], self.A[r + 3, c + 2] = 1.0, mu
            self.A[r + 4, c + 2] = 1.0  # f_min <= fz <= f_max
            self.lo[r:r + 4] = (-1e20, 0.0, -1e20, 0.0)
            self.hi[r:r + 4] = (0.0, 1e20, 0.0, 1e20)
        self.backend = make_backend(params["solver"], self.n, a_pattern, np.ones((self.n, self.n), dtype=bool),
                                    {"eps_abs": params["osqp_eps"], "eps_rel": params["osqp_eps"]}
                                    if params["solver"] == "osqp" else None)
        self.H = np.zeros((self.n, self.n))
        self.g = np.zeros(self.n)
        self.reg = np.r_[np.full(self.nv, params["w_qdd"]), np.full(self.nf, params["w_force"])]
        # task gains and weights as arrays once (not converted from the parameter lists every tick)
        self.g3 = {k: _diag3(params[k]) for k in ("lin_kp", "lin_kd", "lin_w", "ang_kd", "ang_w", "torso_kp",
                                                   "torso_kd", "torso_w", "contact_w", "swing_kp", "swing_kd",
                                                   "swing_w", "swing_ori_kp", "swing_ori_kd", "swing_ori_w")}

    # -------------------------------------------------------------------
    def set_state(self, base_pos, base_rot, base_linvel_world, base_angvel_world, q, dq) -> None:
        """Pinocchio configuration and velocity from a world-frame base state."""
        self.q = np.empty(self.model.nq)
        self.q[0:3] = base_pos
        self.q[3:7] = pin.Quaternion(np.asarray(base_rot)).coeffs()
        self.q[7:] = q
        self.v = np.empty(self.nv)
        self.v[0:3] = base_rot.T @ base_linvel_world
        self.v[3:6] = base_rot.T @ base_angvel_world
        self.v[6:] = dq
        m, d = self.model, self.data
        pin.computeAllTerms(m, d, self.q, self.v)
        pin.updateFramePlacements(m, d)
        self.M = d.M.copy()
        self.M = np.triu(self.M) + np.triu(self.M, 1).T
        self.nle = d.nle.copy()
        self.com = d.com[0].copy()
        self.vcom = d.vcom[0].copy()
        self.Ag = d.Ag.copy()
        self.dAg_v = d.dAg @ self.v
        self.hg = self.Ag @ self.v

    def frame_jacobian(self, fid: int) -> np.ndarray:
        return pin.getFrameJacobian(self.model, self.data, fid, LWA)

    def frame_drift(self, fid: int) -> np.ndarray:
        """dJ v of the frame (classical acceleration at zero qdd), linear and angular."""
        return pin.getFrameClassicalAcceleration(self.model, self.data, fid, LWA).vector

    def frame_velocity(self, fid: int) -> np.ndarray:
        return pin.getFrameVelocity(self.model, self.data, fid, LWA).vector

    # -------------------------------------------------------------------
    def tasks(self, ref: WbcReference):
        """Yield (name, J, drift, a_des, weight) for every active task (also used by tests)."""
        g = self.g3
        m = self.mass
        # linear momentum: d/dt (m c') = A_g[0:3] qdd + dA_g v [0:3]
        kp, kd = g["lin_kp"], g["lin_kd"]
        target = np.where(np.isnan(ref.com_pos), self.com, ref.com_pos)  # NaN: no position tracking on that axis
        a_lin = kp * (target - self.com) + kd * (ref.com_vel - self.vcom)
        if ref.com_acc_ff is not None:
            a_lin = a_lin + ref.com_acc_ff
        yield "linear_momentum", self.Ag[0:3], self.dAg_v[0:3], m * a_lin, g["lin_w"]
        # angular momentum damped to zero (13)
        k = self.hg[3:6]
        yield "angular_momentum", self.Ag[3:6], self.dAg_v[3:6], -g["ang_kd"] * k, g["ang_w"]
        # torso orientation (9b), world frame
        jb = self.frame_jacobian(self.base_id)
        rot = self.data.oMf[self.base_id].rotation
        err_body = pin.log3(rot.T @ ref.torso_rot)
        omega = self.frame_velocity(self.base_id)[3:6]
        a_rot = g["torso_kp"] * (rot @ err_body) - g["torso_kd"] * omega
        yield "torso_orientation", jb[3:6], self.frame_drift(self.base_id)[3:6], a_rot, g["torso_w"]
        # stance contacts (12) as soft tasks
        for j, (side, _tag) in enumerate(CONTACTS):
            if ref.stance.get(side, False):
                fid = self.contact_ids[j]
                yield (f"contact_{j}", self.frame_jacobian(fid)[0:3], self.frame_drift(fid)[0:3], np.zeros(3),
                       g["contact_w"])
        # swing ankle position and foot orientation (pitch, yaw)
        for side, (p_ref, v_ref, a_ref) in ref.swing_pos.items():
            fid = self.ankle_ids[side]
            J = self.frame_jacobian(fid)
            vel = self.frame_velocity(fid)
            pos = self.data.oMf[fid].translation
            a_des = a_ref + g["swing_kp"] * (p_ref - pos) + g["swing_kd"] * (v_ref - vel[0:3])
            yield f"swing_position_{side}", J[0:3], self.frame_drift(fid)[0:3], a_des, g["swing_w"]
            # foot orientation: keep the sole level (pitch) and at the reference yaw, in the heading frame
            rf = self.data.oMf[fid].rotation
            yaw = ref.swing_yaw.get(side, 0.0)
            target = pin.rpy.rpyToMatrix(0.0, 0.0, yaw) @ self.robot_foot_offset
            err_w = rf @ pin.log3(rf.T @ target)
            heading = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
            err_h = heading.T @ err_w
            w_h = heading.T @ vel[3:6]
            kp_o, kd_o = g["swing_ori_kp"], g["swing_ori_kd"]
            a_h = kp_o * err_h - kd_o * w_h
            J_h = heading.T @ J[3:6]
            drift_h = heading.T @ self.frame_drift(fid)[3:6]
            yield f"swing_orientation_{side}", J_h, drift_h, a_h, g["swing_ori_w"]

    @property
    def sole_to_ankle(self) -> float:
        """x offset of the ankle from the sole centre along the foot [m] (the plan's footholds are sole centres)."""
        self.robot_foot_offset  # noqa: B018 - computes the stand-pose frames
        return self._sole_to_ankle

    @property
    def robot_foot_offset(self) -> np.ndarray:
        """Rotation of the ankle frame when the foot is level and faces +x (the stand pose)."""
        if not hasattr(self, "_foot_offset"):
            m, d = self.model, self.model.createData()
            q = pin.neutral(m)
            q[7:] = self.robot.stand_joint_positions
            pin.framesForwardKinematics(m, d, q)
            self._foot_offset = d.oMf[self.ankle_ids["l"]].rotation.copy()
            sole = d.oMf[self.robot.frame_id(desc.SOLE_FRAMES["l"])].translation
            self._sole_to_ankle = float(d.oMf[self.ankle_ids["l"]].translation[0] - sole[0])
        return self._foot_offset

    def solve(self, ref: WbcReference) -> WbcOutput:
        p, nv = self.p, self.nv
        self.H[:] = 0.0
        self.g[:] = 0.0
        self.H[np.diag_indices(self.n)] = 2.0 * self.reg
        # every task ||J qdd + drift - a_des||^2_W, rows stacked: one J^T W J product for all
        rows = list(self.tasks(ref))
        J = np.vstack([t[1] for t in rows])
        w = np.concatenate([t[4] for t in rows])
        e = np.concatenate([t[2] - t[3] for t in rows])
        Jw = J * w[:, None]
        self.H[:nv, :nv] += 2.0 * J.T @ Jw
        self.g[:nv] += 2.0 * Jw.T @ e
        # (8b): S_f (M qdd + nle - Jc^T f) = 0
        jc = np.vstack([self.frame_jacobian(fid)[0:3] for fid in self.contact_ids])  # (12, nv)
        self.jc = jc
        A, lo, hi = self.A, self.lo, self.hi
        A[0:6, :nv] = self.M[0:6]
        A[0:6, nv:] = -jc[:, 0:6].T
        lo[0:6] = hi[0:6] = -self.nle[0:6]
        for j, (side, _tag) in enumerate(CONTACTS):
            r = 6 + 5 * j
            if ref.stance.get(side, False):
                lo[r + 4], hi[r + 4] = p["f_min"], p["f_max"]
            else:
                lo[r + 4] = hi[r + 4] = 0.0
        res = self.backend.solve(self.H, self.g, A, lo, hi)
        x = res.x
        ok = res.status == SOLVED and x is not None and bool(np.all(np.isfinite(x)))
        if not ok:
            return WbcOutput(np.zeros(desc.N_JOINTS), np.zeros(nv), np.zeros((4, 3)), res.status if res.status != 1
                             else -10, res.solve_time_us, math.inf)
        qdd, f = x[:nv], x[nv:]
        gen = self.M @ qdd + self.nle - jc.T @ f
        tau = np.clip(gen[6:], -desc.TORQUE_LIMIT, desc.TORQUE_LIMIT)
        return WbcOutput(tau, qdd, f.reshape(4, 3), SOLVED, res.solve_time_us, float(np.abs(gen[0:6]).max()))
