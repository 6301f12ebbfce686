"""Weighted-QP inverse-dynamics whole-body controller (paper V, eq. 7-13). No rclpy.

Decision vector x = [qdd (nv = 16), f (3 per contact point: left toe, left heel,
right toe, right heel)] = 28 values.

    min  sum_i || J_i qdd + dJ_i v - a_i^des ||^2_{W_i} + ||f||^2_{W_f} + ||qdd||^2_{W_qdd}     (8a)
    s.t. S_f (H qdd + C v + G - sum_j J_cj^T f_j) = 0                                           (8b)
         friction pyramid and normal-force bounds per contact point                           (11)

Tasks (Table II), the list in one place (``TASKS``): linear momentum (CoM height
tracked with high priority, horizontal velocity loosely), angular momentum
damped to zero (13), torso orientation (all three angles, SO(3) log), stance
contact (zero contact acceleration as a soft task, 12), swing ankle position and
swing foot pitch and yaw. Every task owns a fixed block of rows of one stacked
task matrix; a task that is off this tick (a swing foot's contact rows, the swing
rows while standing) has weight zero (V-F: task transition by weights), so the
problem keeps its shape and one J^T W J product builds the Hessian. Each task's gains and weight are the
parameter group ``tasks.<name>`` (bruce_wbc.config.TASK_GAINS). One task acts on the forces, not on
qdd: the stance foot's centre of pressure at its sole centre (``cop_w``, single stance; ``_cop_task``). Torques (10):
tau = S_a (H qdd + C v + G - sum J_c^T f), clamped to the actuator limit.
Dynamics, Jacobians and drifts come from Pinocchio, each computed once per tick.

The tick is written for speed: every array is allocated once, small numpy calls
are avoided on the hot path (each costs 0.5-10 us here, more than the arithmetic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from bruce_common.params import ParamValues
from bruce_common.qp import SOLVED, make_backend
from bruce_description import model as desc

from . import kernels as K
from .config import REGULARISATION_GROUP, TASK_GROUP, task_gain_names

GRAVITY = desc.GRAVITY
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
CONTACTS = (("l", "toe"), ("l", "heel"), ("r", "toe"), ("r", "heel"))
_ZERO3 = np.zeros(3)
_NO_YAW_RATE = (0.0, 0.0)  # a swing yaw reference without its rate and acceleration: at rest


@dataclass
class WbcReference:
    """What the tasks track this tick (world frame)."""

    com_pos: np.ndarray  # (3,) CoM reference (x, y used with the horizontal Kp, NaN = not tracked; z = height)
    com_vel: np.ndarray  # (3,)
    torso_rot: np.ndarray  # (3, 3)
    stance: dict  # {"l": bool, "r": bool}: feet in stance (contact task active, forces allowed)
    swing_pos: dict = field(default_factory=dict)  # side -> (p, v, a) ankle references (at most one side)
    swing_yaw: dict = field(default_factory=dict)  # side -> yaw of the swing foot [rad]
    com_acc_ff: np.ndarray | None = None  # (3,) feed-forward CoM acceleration (walking: the LIPM's) [m/s^2]
    swing_yaw_rate: dict = field(default_factory=dict)  # side -> (rate [rad/s], acceleration [rad/s^2]) of swing_yaw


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


def yaw_matrix(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# --- tasks ----------------------------------------------------------------------------------------------
# A task: a name, its rows, its parameter group (tasks.<name>: its gains and weight, bruce_wbc.config.TASK_GAINS),
# and an update that writes its block of the stacked task (the arithmetic is in bruce_wbc.kernels). The list of
# tasks is TASKS, below.
class Task:
    """One block of rows of the stacked task: ``update`` writes its Jacobian rows, drift dJ v, desired
    acceleration and weight into the given views (weight zero = the task is off this tick)."""

    name = "task"
    rows = 3
    gains: tuple = ()  # its gains' and weight's names in its group tasks.<name>, its kernel's order (TASK_GAINS)

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        cls.gains = task_gain_names(cls.name)

    def __init__(self, core: WholeBodyController):
        self.core = core
        group = core.p.group(f"{TASK_GROUP}.{self.name}")
        self.g = [_diag3(getattr(group, k)) for k in self.gains]  # arrays once, not converted every tick

    def update(self, ref: WbcReference, J: np.ndarray, drift: np.ndarray, a_des: np.ndarray,
               w: np.ndarray) -> None:  # pragma: no cover - interface
        raise NotImplementedError


class LinearMomentumTask(Task):
    """m (a_ff + Kp (c_ref - c) + Kd (c'_ref - c')) on the centroidal linear momentum (Table II)."""

    name = "linear_momentum"

    def update(self, ref, J, drift, a_des, w):
        c = self.core
        ff = ref.com_acc_ff if ref.com_acc_ff is not None else _ZERO3
        K.linear_momentum_task(J, drift, a_des, w, c.Ag, c.dAg_v, c.com, c.vcom, c.mass, ref.com_pos, ref.com_vel,
                               ff, *self.g)


class AngularMomentumTask(Task):
    """Centroidal angular momentum damped to zero (13)."""

    name = "angular_momentum"

    def update(self, ref, J, drift, a_des, w):
        c = self.core
        K.angular_momentum_task(J, drift, a_des, w, c.Ag, c.dAg_v, c.hg, *self.g)


class TorsoOrientationTask(Task):
    """All three torso angles, world frame (9b)."""

    name = "torso"

    def update(self, ref, J, drift, a_des, w):
        c = self.core
        K.orientation_task(J, drift, a_des, w, c.J_base, c.drift_base, c.vel_base, c.base_rot_fk, ref.torso_rot,
                           *self.g)


class StanceContactTask(Task):
    """Zero acceleration of every contact point of a stance foot (12), as a soft task."""

    name = "contact"
    rows = 3 * len(CONTACTS)

    def update(self, ref, J, drift, a_des, w):
        c = self.core
        K.contact_task(J, drift, a_des, w, c.Jc, c.drift_c, bool(ref.stance.get("l", False)),
                       bool(ref.stance.get("r", False)), *self.g)


class SwingPositionTask(Task):
    """The swing ankle on its trajectory: a_ref + Kp (p_ref - p) + Kd (v_ref - v)."""

    name = "swing"

    def update(self, ref, J, drift, a_des, w):
        c = self.core
        side = c.swing_side
        if side is None:
            K.task_off(w)
            return
        p_ref, v_ref, a_ref = ref.swing_pos[side]
        K.swing_position_task(J, drift, a_des, w, c.J_ankle[side], c.drift_ankle[side], c.vel_ankle[side],
                              c.pos_ankle[side], p_ref, v_ref, a_ref, *self.g)


class SwingOrientationTask(Task):
    """The swing foot level (pitch) and at the reference yaw, in the heading frame (roll unused: line foot)."""

    name = "swing_orientation"

    def update(self, ref, J, drift, a_des, w):
        c = self.core
        side = c.swing_side
        if side is None:
            K.task_off(w)
            return
        K.swing_orientation_task(J, drift, a_des, w, c.J_ankle[side], c.drift_ankle[side], c.vel_ankle[side],
                                 c.rot_ankle[side], c.robot_foot_offset, float(ref.swing_yaw.get(side, 0.0)),
                                 *ref.swing_yaw_rate.get(side, _NO_YAW_RATE),
                                 *self.g)


TASKS = (LinearMomentumTask, AngularMomentumTask, TorsoOrientationTask, StanceContactTask, SwingPositionTask,
         SwingOrientationTask)


class WholeBodyController:
    def __init__(self, params: ParamValues, robot: desc.RobotModel | None = None):
        self.p = params
        self.robot = robot or desc.model_from_param(params.model_file)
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
        mu = params.friction
        for j in range(len(CONTACTS)):
            r, c = 6 + 5 * j, self.nv + 3 * j
            self.A[r, c], self.A[r, c + 2] = 1.0, -mu  # fx - mu fz <= 0
            self.A[r + 1, c], self.A[r + 1, c + 2] = 1.0, mu  # fx + mu fz >= 0
            self.A[r + 2, c + 1], self.A[r + 2, c + 2] = 1.0, -mu
            self.A[r + 3, c + 1], self.A[r + 3, c + 2] = 1.0, mu
            self.A[r + 4, c + 2] = 1.0  # f_min <= fz <= f_max
            self.lo[r:r + 4] = (-1e20, 0.0, -1e20, 0.0)
            self.hi[r:r + 4] = (0.0, 1e20, 0.0, 1e20)
        self._fz_rows = [6 + 5 * j + 4 for j in range(len(CONTACTS))]
        self.backend = make_backend(params.solver, self.n, a_pattern, np.ones((self.n, self.n), dtype=bool),
                                    {"eps_abs": params.osqp_eps, "eps_rel": params.osqp_eps}
                                    if params.solver == "osqp" else None)
        self.H = np.zeros((self.n, self.n))
        self.g = np.zeros(self.n)
        reg = params.group(REGULARISATION_GROUP)
        self.reg_qdd = float(reg.qdd)
        self.H[self.nv:, self.nv:] = np.diag(np.full(self.nf, 2.0 * reg.force))  # constant
        self._H_forces = self.H[self.nv:, self.nv:].copy()
        self.cop_w = float(params.cop_w)
        self.f_min, self.f_max = params.f_min, params.f_max
        # the task registry: one block of rows each, stacked
        self.tasks_list = [cls(self) for cls in TASKS]
        self.task_rows = {}
        r = 0
        for t in self.tasks_list:
            self.task_rows[t.name] = slice(r, r + t.rows)
            r += t.rows
        self.n_rows = r
        self.J = np.zeros((r, self.nv))
        self.drift = np.zeros(r)
        self.a_des = np.zeros(r)
        self.w = np.zeros(r)
        self._views = [(t, self.J[s], self.drift[s], self.a_des[s], self.w[s])
                       for t, s in ((t, self.task_rows[t.name]) for t in self.tasks_list)]
        # per-tick model quantities (filled by set_state)
        self.q = pin.neutral(self.model)
        self.v = np.zeros(self.nv)
        self.Jc = np.zeros((self.nf, self.nv))
        self.drift_c = np.zeros(self.nf)
        self.J_base = np.zeros((6, self.nv))
        self.drift_base = np.zeros(6)
        self.vel_base = np.zeros(6)
        self.J_ankle, self.drift_ankle, self.vel_ankle = {}, {}, {}
        # views of Pinocchio's data, which set_state's computeAllTerms and updateFramePlacements fill in place
        # (eigenpy hands out views of the Eigen storage, allocated once by createData)
        d = self.data
        self.M = d.M  # full and symmetric in Pinocchio 4 (checked once at construction)
        self.nle, self.com, self.vcom, self.Ag, self._dAg = d.nle, d.com[0], d.vcom[0], d.Ag, d.dAg
        self.pos_ankle = {s: d.oMf[fid].translation for s, fid in self.ankle_ids.items()}
        self.rot_ankle = {s: d.oMf[fid].rotation for s, fid in self.ankle_ids.items()}
        # each foot's contact points (CONTACTS order) as offsets in its ankle frame, and their rows in Jc
        self._foot_rows, self._foot_offsets = {}, {}
        for side in desc.SIDES:
            ids = [(j, self.contact_ids[j]) for j, (s_, _tag) in enumerate(CONTACTS) if s_ == side]
            anchor = self.model.frames[self.ankle_ids[side]]
            offsets = []
            for _j, fid in ids:
                fr = self.model.frames[fid]
                if fr.parentJoint != anchor.parentJoint:
                    raise RuntimeError(f"contact frame {fr.name} is not on the {side} ankle's body")
                offsets.append((anchor.placement.inverse() * fr.placement).translation)
            self._foot_rows[side] = 3 * ids[0][0]
            self._foot_offsets[side] = np.array(offsets)
        # the stance CoP task's block per stance side: the fz entries of its points, 2 w d d^T (d: each point's
        # offset along the foot from the sole centre)
        self._cop_blocks = {}
        for side in desc.SIDES:
            pts = self._foot_offsets[side]  # toe, heel in the ankle frame
            along = pts[0] - pts[1]
            d = (pts - pts.mean(axis=0)).dot(along / np.linalg.norm(along))
            idx = self._foot_rows[side] + 3 * np.arange(len(d)) + 2
            self._cop_blocks[side] = (np.ix_(idx, idx), 2.0 * self.cop_w * np.outer(d, d))
        self.swing_side: str | None = None
        self.robot_foot_offset  # noqa: B018 - the stand-pose frames, once
        self._check_pinocchio_data()

    def _check_pinocchio_data(self) -> None:
        """The tick uses data.M as a full symmetric matrix (Pinocchio 4 fills both triangles; older
        versions filled the upper one only): fail loudly at start-up rather than compute wrong torques."""
        m, d = self.model, self.model.createData()
        q = pin.neutral(m)
        q[7:] = self.robot.stand_joint_positions + 0.1
        pin.computeAllTerms(m, d, q, np.full(self.nv, 0.1))
        if not np.allclose(d.M, d.M.T, atol=1e-12):
            raise RuntimeError("pinocchio.computeAllTerms left data.M unsymmetric: this Pinocchio is not supported")
        # the views bound at construction must follow the data (a Pinocchio whose accessors return copies would
        # leave the controller on the first state's model)
        self.set_state(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), q[7:], np.full(desc.N_JOINTS, 0.1))
        d = self.data
        fresh = (d.M, d.nle, d.com[0], d.vcom[0], d.Ag, *(d.oMf[f].translation for f in self.ankle_ids.values()),
                 *(d.oMf[f].rotation for f in self.ankle_ids.values()))
        bound = (self.M, self.nle, self.com, self.vcom, self.Ag, *self.pos_ankle.values(), *self.rot_ankle.values())
        if not all(np.array_equal(a, b) for a, b in zip(bound, fresh)) or not np.array_equal(self._dAg, d.dAg):
            raise RuntimeError("this Pinocchio's data accessors return copies, not views: not supported")

    # -------------------------------------------------------------------
    def set_state(self, base_pos, base_rot, base_linvel_world, base_angvel_world, q, dq) -> None:
        """Pinocchio configuration and velocity from a world-frame base state; every model quantity the
        tasks, (8b) and (10) use, computed once. M, nle, the CoM, Ag and the frames' placements are views of
        Pinocchio's data (bound at construction), updated in place here."""
        base_rot = np.asarray(base_rot, dtype=float)
        if len(q) != self.nv - 6 or len(dq) != self.nv - 6:  # the compiled copy below does not check
            raise ValueError(f"set_state: {len(q)} joint positions and {len(dq)} velocities for {self.nv - 6} joints")
        # the torso is the free flyer's own frame: in LOCAL_WORLD_ALIGNED its Jacobian is [R 0; 0 R] on the
        # base columns, its drift zero, its velocity the world-frame base twist (no Pinocchio call needed)
        K.base_state(self.q, self.J_base, self.vel_base, base_pos, base_rot, q, base_linvel_world, base_angvel_world)
        rt = base_rot.T
        self.v[0:3] = rt.dot(base_linvel_world)
        self.v[3:6] = rt.dot(base_angvel_world)
        self.v[6:] = dq
        m, d = self.model, self.data
        pin.computeAllTerms(m, d, self.q, self.v)
        pin.updateFramePlacements(m, d)
        self.dAg_v = self._dAg.dot(self.v)
        self.hg = self.Ag.dot(self.v)
        self.base_rot_fk = base_rot
        for side, fid in self.ankle_ids.items():
            J6 = pin.getFrameJacobian(m, d, fid, LWA)
            drift6 = pin.getFrameClassicalAcceleration(m, d, fid, LWA).vector
            vel6 = pin.getFrameVelocity(m, d, fid, LWA).vector
            self.J_ankle[side], self.drift_ankle[side], self.vel_ankle[side] = J6, drift6, vel6
            # the foot's toe and heel from its ankle frame (one Jacobian per foot, not one per point)
            K.foot_points(self.Jc, self.drift_c, self._foot_rows[side], J6, drift6, vel6, self.rot_ankle[side],
                          self._foot_offsets[side])

    def frame_jacobian(self, fid: int) -> np.ndarray:
        return pin.getFrameJacobian(self.model, self.data, fid, LWA)

    def frame_drift(self, fid: int) -> np.ndarray:
        """dJ v of the frame (classical acceleration at zero qdd), linear and angular."""
        return pin.getFrameClassicalAcceleration(self.model, self.data, fid, LWA).vector

    def frame_velocity(self, fid: int) -> np.ndarray:
        return pin.getFrameVelocity(self.model, self.data, fid, LWA).vector

    @property
    def jc(self) -> np.ndarray:
        """The stacked contact-point Jacobians (12, nv) of the last state (toe/heel, left then right)."""
        return self.Jc

    # -------------------------------------------------------------------
    def _assemble(self, ref: WbcReference) -> None:
        sides = list(ref.swing_pos)
        if len(sides) > 1:
            raise ValueError("at most one swing foot")
        self.swing_side = sides[0] if sides else None
        for task, J, drift, a_des, w in self._views:
            task.update(ref, J, drift, a_des, w)

    def tasks(self, ref: WbcReference):
        """Yield (name, J, drift, a_des, weight) of every task block that is on this tick (also used by
        tests); blocks of several parts (the contact points, the sides) are named by part."""
        self._assemble(ref)
        for task in self.tasks_list:
            s = self.task_rows[task.name]
            if task.name == "contact":
                for j in range(len(CONTACTS)):
                    r = slice(s.start + 3 * j, s.start + 3 * j + 3)
                    if self.w[r].any():
                        yield f"contact_{j}", self.J[r].copy(), self.drift[r].copy(), self.a_des[r].copy(), \
                            self.w[r].copy()
                continue
            if not self.w[s].any():
                continue
            name = task.name if not task.name.startswith("swing") else f"{task.name}_{self.swing_side}"
            yield name, self.J[s].copy(), self.drift[s].copy(), self.a_des[s].copy(), self.w[s].copy()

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

    def _cop_task(self) -> None:
        """Single stance: w (sum_i d_i fz_i)^2 on the stance foot's toe and heel normal forces, d_i the point's
        offset along the foot from the sole centre: zero when the centre of pressure is at the sole centre."""
        Hf = self.H[self.nv:, self.nv:]
        Hf[:] = self._H_forces
        if self.swing_side is None:
            return
        cells, block = self._cop_blocks["r" if self.swing_side == "l" else "l"]
        Hf[cells] += block

    def solve(self, ref: WbcReference) -> WbcOutput:
        nv = self.nv
        self._assemble(ref)
        stance_l, stance_r = bool(ref.stance.get("l", False)), bool(ref.stance.get("r", False))
        # every task ||J qdd + drift - a_des||^2_W, rows stacked: one J^T W J for all; (8b); bounds (11)
        K.build_qp(self.H, self.g, self.A, self.lo, self.hi, self.J, self.drift, self.a_des, self.w,
                   self.reg_qdd, self.M, self.nle, self.Jc, stance_l, stance_r, self.f_min, self.f_max)
        if self.cop_w > 0.0:
            self._cop_task()
        res = self.backend.solve(self.H, self.g, self.A, self.lo, self.hi)
        x = res.x
        ok = res.status == SOLVED and x is not None and math.isfinite(float(x.dot(x)))
        if not ok:
            return WbcOutput(np.zeros(desc.N_JOINTS), np.zeros(nv), np.zeros((4, 3)), res.status if res.status != SOLVED
                             else -10, res.solve_time_us, math.inf)
        tau = np.empty(desc.N_JOINTS)
        residual = K.joint_torques(tau, self.M, self.nle, self.Jc, x, desc.TORQUE_LIMIT)  # (10)
        return WbcOutput(tau, x[:nv], x[nv:].reshape(4, 3), SOLVED, res.solve_time_us, residual)
