"""Floating-base identification: the torso the hung experiment cannot see (no rclpy).

Hung, the torso is welded to the world, so its mass and inertia never enter the joint
torques. Standing and walking, they do -- but through the unknown contact forces:

    Y(q, v, a) psi + A a + B v = S^T tau + J_c(q)^T f.

Projecting onto the null space of the contact points' Jacobian removes f without a
force sensor (Mistry, Schaal, Yamane 2009; the contact points are the toe and heel
spheres whose switches are closed, each a point force):

    P = N^T,  J_c N = 0   ->   P Y psi = P (S^T tau - A a - B v).

With one foot down (two points, 6 rows, rank 5 on a line foot) that leaves 11 equations
per sample; with both, 6. The base rows of Y carry every body's parameters, the torso's
included, so the projected data identify the total mass and the torso's first moment
that the hung data lack; stacked with the hung data (eq. 1, the same log-det prior) they
identify the whole robot.

The data: the true robot walking a tour under the nominal controller (in-process
lockstep); the base state (pose and twist) comes from the sim with noise standing in for
the estimator, joint angles are encoder-quantised, torques carry current-sense noise.
Samples within ``settle_s`` of a contact change are dropped (impacts are not in a
filtered rigid-body model).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bruce_description import model as desc


class FloatingRobot:
    """The full (free-flyer) Pinocchio model, its torque regressor and the contact projection."""

    def __init__(self, robot: desc.RobotModel | None = None):
        self.robot = robot or desc.default_model()
        self.model = self.robot.pin_model
        self.data = self.model.createData()
        self.nv = self.model.nv
        self.n_bodies = self.model.njoints - 1  # torso (the free flyer's body) + 10 leg links
        self.psi0 = np.concatenate([self.model.inertias[j].toDynamicParameters()
                                    for j in range(1, self.model.njoints)])
        self.armature = np.asarray(self.model.armature).copy()
        # the toe and heel points in the order of the foot-switch vector
        self.point_ids = [self.robot.frame_id(f"{tag}_{side}") for side, tag in desc.SWITCH_ORDER]

    def regressor(self, q, v, a) -> np.ndarray:
        import pinocchio as pin

        return pin.computeJointTorqueRegressor(self.model, self.data, q, v, a).copy()

    def projector(self, q, contacts) -> np.ndarray:
        """Rows spanning the complement of the contact forces' range: P J_c^T = 0, P P^T = 1."""
        import pinocchio as pin

        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        rows = [pin.getFrameJacobian(self.model, self.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[0:3]
                for fid, c in zip(self.point_ids, contacts) if c]
        if not rows:
            return np.eye(self.nv)
        jc = np.vstack(rows)
        _u, s, vt = np.linalg.svd(jc)
        rank = int(np.sum(s > 1e-9 * s[0]))
        return vt[rank:]

    def projected(self, Q, V, A, TAU, C) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stacked P Y (rows x 10 n_bodies), P (S^T tau - A a) and the damping columns P S^T diag(dq)."""
        ys, bs, ds = [], [], []
        for q, v, a, tau, c in zip(Q, V, A, TAU, C):
            p = self.projector(q, c)
            ys.append(p @ self.regressor(q, v, a))
            bs.append(p[:, 6:] @ tau - p @ (self.armature * a))
            ds.append(p[:, 6:] * v[6:])
        return np.vstack(ys), np.concatenate(bs), np.vstack(ds)


@dataclass
class FloatingRecording:
    t: np.ndarray
    q: np.ndarray  # Pinocchio configuration (nq): base pose (quaternion xyzw) + joints
    v: np.ndarray  # Pinocchio velocity (nv): base twist in the base frame + joint rates
    tau: np.ndarray  # measured joint torques
    contacts: np.ndarray  # (T, 4) bool, desc.SWITCH_ORDER
    accel: np.ndarray  # (T, 3) the IMU's specific force over the sample's control period (torso frame, at the origin)
    meta: dict = field(default_factory=dict)


def _rot_t_gravity(q: np.ndarray) -> np.ndarray:
    """R^T g for the Pinocchio base quaternion (x, y, z, w)."""
    x, y, z, w = q[3:7]
    # the third row of R (world z in the base frame), times -g
    return -desc.GRAVITY * np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])


def prepare(rec: FloatingRecording, cutoff_hz: float = 20.0, decimate: int = 10, settle_s: float = 0.06,
            trim_s: float = 1.0):
    """Zero-phase low-pass of joint angles, base twist and torques; joint rates by backward and all
    accelerations by forward differences (the torque sample i is held over [t_i, t_i+1], so the
    acceleration it causes is (v_i+1 - v_i) / dt -- a central difference here costs 5x the model
    error); samples near a contact change (impacts, filter ringing) or without contact dropped;
    decimated. Returns q, v, a, tau, contacts (Pinocchio conventions)."""
    from scipy.signal import butter, filtfilt

    dt = float(np.median(np.diff(rec.t)))
    b, a = butter(4, min(cutoff_hz * 2 * dt, 0.99))
    qj = filtfilt(b, a, rec.q[:, 7:], axis=0)
    dqj = np.zeros_like(qj)
    dqj[1:] = (qj[1:] - qj[:-1]) / dt
    dqj[0] = dqj[1]
    vb = filtfilt(b, a, rec.v[:, 0:6], axis=0)
    tau = filtfilt(b, a, rec.tau, axis=0)
    v = np.hstack([vb, dqj])
    acc = np.zeros_like(v)
    acc[:-1] = (v[1:] - v[:-1]) / dt
    # base linear acceleration from the accelerometer (differentiating an estimated velocity would
    # put ~4 m/s^2 of noise on it): d/dt (R^T p') = f + R^T g - w x (R^T p')
    rot_t_g = np.array([_rot_t_gravity(x) for x in rec.q])
    lin = rec.accel + rot_t_g - np.cross(vb[:, 3:6], vb[:, 0:3])
    acc[:, 0:3] = filtfilt(b, a, lin, axis=0)
    q = rec.q.copy()
    q[:, 7:] = qj
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    change = np.any(rec.contacts[1:] != rec.contacts[:-1], axis=1)
    change_t = rec.t[1:][change]
    near = np.zeros(len(rec.t), dtype=bool)
    if len(change_t):
        k = np.searchsorted(change_t, rec.t)
        before = np.abs(rec.t - change_t[np.clip(k - 1, 0, len(change_t) - 1)])
        after = np.abs(change_t[np.clip(k, 0, len(change_t) - 1)] - rec.t)
        near = np.minimum(before, after) < settle_s
    keep = ~near & rec.contacts.any(axis=1) & (rec.t > rec.t[0] + trim_s) & (rec.t < rec.t[-1] - trim_s)
    sel = np.flatnonzero(keep)[::decimate]
    return q[sel], v[sel], acc[sel], tau[sel], rec.contacts[sel]


def identify_whole(hung, hung_data, robot: FloatingRobot, floating_rows, lam: float = 1e-4,
                   solver: str = "CLARABEL", floating_weight: float = 1.0):
    """Eq. (1) over the whole robot: the hung rows (legs; torso columns zero) stacked with the
    contact-projected floating rows (every body; ``robot.projected(...)``), one log-det prior on all
    11 pseudo-inertias, the joints' viscous damping shared. Returns (psi (110, torso first),
    damping (10), status, condition of the projected floating rows on their identifiable subspace,
    its rank)."""
    from . import core

    q, dq, ddq, tau = hung_data
    n_legs = hung.n
    gamma_h = hung.stacked(q, dq, ddq)
    a_h = np.hstack([np.zeros((gamma_h.shape[0], 10)), gamma_h, core.damping_columns(dq)])
    y_h = (tau - ddq * hung.armature).ravel()
    y_f_mat, y_f, d_f = floating_rows
    a_f = np.hstack([y_f_mat, d_f])
    basis, s = core.identifiable_basis(y_f_mat)
    x, status = core.solve_regularised([(a_h, y_h, 1.0), (a_f, y_f, floating_weight)], robot.psi0, n_legs, lam,
                                       solver)
    n = 10 * robot.n_bodies
    return x[:n], x[n:], status, float(s[0] / s[basis.shape[1] - 1]), int(basis.shape[1])


def projected_rmse(floating_rows, psi: np.ndarray, damping=None) -> float:
    """RMS of P (Y psi + A a + B v - S^T tau) over rows from ``FloatingRobot.projected``: how well a
    model explains the walking data without knowing the contact forces."""
    y_mat, y, d = floating_rows
    r = y_mat @ psi - y + (d @ damping if damping is not None else 0.0)
    return float(np.sqrt(np.mean(r ** 2)))
