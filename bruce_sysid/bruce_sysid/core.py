"""Identification of the legs' mass-inertial parameters on the hung robot (paper III.D, eq. 1).

Pipeline (no rclpy):
  1. `HungRobot`: the Pinocchio model with the torso fixed (the free flyer locked at the
     stand pose), its joint-torque regressor tau = Y(q, dq, ddq) psi + armature ddq +
     damping dq, with psi the 10 dynamic parameters per link (m, m c, I about the joint
     frame origin) in Pinocchio's order.
  2. `FourierExcitation`: finite Fourier series per joint, optimised for the condition
     number of the stacked regressor restricted to the identifiable subspace, within
     position/velocity/acceleration/torque limits.
  3. `simulate_hung`: the excitation on a fixed-base MuJoCo robot whose links differ from
     the nominal model (the "true" robot), tracked with computed-torque + PD; measured
     q and tau with encoder quantisation and current noise.
  4. `prepare`: zero-phase low-pass filtering, differentiation to dq and ddq.
  5. `identify`: eq. (1): least squares plus lambda times the log-det (Bregman) divergence of
     every link's pseudo-inertia from the nominal one (Lee, Wensing, Park), solved with
     cvxpy (Clarabel or SCS); every identified link has a positive-definite pseudo-inertia.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bruce_description import model as desc

N_PARAMS = 10  # per link


# --- model ---------------------------------------------------------------------------------------
class HungRobot:
    def __init__(self, robot: desc.RobotModel | None = None):
        import pinocchio as pin

        self.robot = robot or desc.default_model()
        full = self.robot.pin_model
        q_lock = desc.mj_to_pin_q(self.robot.stand_qpos)
        q_lock[0:7] = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)  # torso upright, hung at 1 m (as simulate_hung)
        self.model = pin.buildReducedModel(full, [1], q_lock)
        self.data = self.model.createData()
        self.n = self.model.nv
        self.psi0 = np.concatenate([self.model.inertias[j].toDynamicParameters()
                                    for j in range(1, self.model.njoints)])
        self.armature = np.asarray(self.model.armature).copy()
        self.q_stand = self.robot.stand_joint_positions.copy()
        lim = self.robot.limits
        self.q_min, self.q_max = np.asarray(lim.lower, dtype=float), np.asarray(lim.upper, dtype=float)
        self.link_names = [self.model.names[j] for j in range(1, self.model.njoints)]

    def regressor(self, q, dq, ddq) -> np.ndarray:
        import pinocchio as pin

        return pin.computeJointTorqueRegressor(self.model, self.data, q, dq, ddq).copy()

    def stacked(self, Q, DQ, DDQ) -> np.ndarray:
        """(len(Q) * n, 10 n) observation matrix Gamma."""
        return np.vstack([self.regressor(q, dq, ddq) for q, dq, ddq in zip(Q, DQ, DDQ)])

    def rnea(self, q, dq, ddq) -> np.ndarray:
        import pinocchio as pin

        return pin.rnea(self.model, self.data, q, dq, ddq).copy()


def pseudo_inertia(psi_link: np.ndarray) -> np.ndarray:
    """4x4 pseudo-inertia J = [[Sigma, h], [h^T, m]] with Sigma = tr(I)/2 1 - I (Pinocchio's
    order m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz; I about the frame origin)."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = psi_link
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    j = np.zeros((4, 4))
    j[:3, :3], j[:3, 3], j[3, :3], j[3, 3] = sigma, (hx, hy, hz), (hx, hy, hz), m
    return j


def identifiable_basis(gamma: np.ndarray, rtol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal basis (columns) of the identifiable parameter subspace and the singular values."""
    _u, s, vt = np.linalg.svd(gamma, full_matrices=False)
    rank = int(np.sum(s > rtol * s[0]))
    return vt[:rank].T, s


# --- excitation ----------------------------------------------------------------------------------
@dataclass
class ExcitationLimits:
    amplitude: np.ndarray  # per joint, |q - q_stand| <= amplitude [rad]
    velocity: float = 6.0  # [rad/s]
    acceleration: float = 80.0  # [rad/s^2]
    torque: float = 8.0  # [N m] (actuator limit 10.5, margin for the PD)


DEFAULT_AMPLITUDE = np.array([0.3, 0.5, 0.2, 0.6, 0.5] * 2)  # yaw, pitch, roll, knee, ankle per leg


class FourierExcitation:
    """q_j(t) = q0_j + sum_k a_jk/(k w) sin(k w t) - b_jk/(k w) cos(k w t) + c_j, with c_j such
    that q(0) = q0 (Swevers' form); period 2 pi / w."""

    def __init__(self, q0: np.ndarray, period: float = 10.0, harmonics: int = 5):
        self.q0 = np.asarray(q0, dtype=float)
        self.n = len(q0)
        self.w = 2 * math.pi / period
        self.period = period
        self.K = harmonics
        self.coef = np.zeros((self.n, 2, harmonics))

    def set_vector(self, x: np.ndarray) -> None:
        self.coef = np.asarray(x, dtype=float).reshape(self.n, 2, self.K)

    def vector(self) -> np.ndarray:
        return self.coef.ravel().copy()

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.arange(1, self.K + 1)
        wk = self.w * k  # (K,)
        s, c = np.sin(np.outer(t, wk)), np.cos(np.outer(t, wk))  # (T, K)
        a, b = self.coef[:, 0, :], self.coef[:, 1, :]  # (n, K)
        q = self.q0 + s @ (a / wk).T - c @ (b / wk).T + (b / wk).sum(axis=1)
        dq = c @ a.T + s @ b.T
        ddq = -s @ (a * wk).T + c @ (b * wk).T
        return q, dq, ddq


def _violation(robot: HungRobot, exc: FourierExcitation, t: np.ndarray, lim: ExcitationLimits) -> float:
    q, dq, ddq = exc.evaluate(t)
    v = 0.0
    v += np.sum(np.maximum(np.abs(q - robot.q_stand) - lim.amplitude, 0.0) ** 2)
    v += np.sum(np.maximum(q - (robot.q_max - 0.05), 0.0) ** 2 + np.maximum((robot.q_min + 0.05) - q, 0.0) ** 2)
    v += np.sum(np.maximum(np.abs(dq) - lim.velocity, 0.0) ** 2) * 0.01
    v += np.sum(np.maximum(np.abs(ddq) - lim.acceleration, 0.0) ** 2) * 1e-4
    tau = np.array([robot.rnea(a, b, c) + robot.armature * c for a, b, c in zip(q, dq, ddq)])
    v += np.sum(np.maximum(np.abs(tau) - lim.torque, 0.0) ** 2)
    return float(v)


def excitation_condition(robot: HungRobot, exc: FourierExcitation, basis: np.ndarray, n_samples: int = 60) -> float:
    t = np.linspace(0.0, exc.period, n_samples, endpoint=False)
    q, dq, ddq = exc.evaluate(t)
    g = robot.stacked(q, dq, ddq) @ basis
    s = np.linalg.svd(g, compute_uv=False)
    return float(s[0] / max(s[-1], 1e-300))


def feasible(robot: HungRobot, exc: FourierExcitation, lim: ExcitationLimits, n_samples: int = 200) -> bool:
    return _violation(robot, exc, np.linspace(0.0, exc.period, n_samples, endpoint=False), lim) < 1e-9


def random_excitation(robot: HungRobot, lim: ExcitationLimits, period: float, harmonics: int,
                      rng: np.random.Generator) -> FourierExcitation:
    """Random coefficients, scaled down until every limit holds (the baseline)."""
    exc = FourierExcitation(robot.q_stand, period, harmonics)
    x = rng.normal(size=exc.coef.size)
    for scale in np.geomspace(1.0, 1e-3, 60):
        exc.set_vector(x * scale)
        if feasible(robot, exc, lim):
            return exc
    raise RuntimeError("no feasible random excitation")


def optimise_excitation(robot: HungRobot, lim: ExcitationLimits, basis: np.ndarray, period: float = 10.0,
                        harmonics: int = 5, seed: int = 0, iters: int = 40, progress=None) -> FourierExcitation:
    """Minimise log cond(Gamma basis) + penalty(limits) from a feasible random start."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(seed)
    exc = random_excitation(robot, lim, period, harmonics, rng)
    t_dense = np.linspace(0.0, period, 100, endpoint=False)
    count = [0]

    def cost(x):
        exc.set_vector(x)
        c = math.log(excitation_condition(robot, exc, basis, 60))
        return c + 1e3 * _violation(robot, exc, t_dense, lim)

    def cb(xk):
        count[0] += 1
        if progress:
            exc.set_vector(xk)
            progress(count[0], excitation_condition(robot, exc, basis, 60))

    res = minimize(cost, exc.vector(), method="L-BFGS-B", options={"maxiter": iters, "eps": 1e-4}, callback=cb)
    return maximise_amplitude(robot, exc, lim, res.x)


def maximise_amplitude(robot: HungRobot, exc: FourierExcitation, lim: ExcitationLimits, x: np.ndarray,
                       iters: int = 20) -> FourierExcitation:
    """The condition number does not see the amplitude; the signal-to-noise ratio does: scale
    the coefficients to the largest feasible multiple (bisection)."""
    lo, hi = 0.0, 4.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        exc.set_vector(x * mid)
        if feasible(robot, exc, lim):
            lo = mid
        else:
            hi = mid
    exc.set_vector(x * lo)
    return exc


# --- data ------------------------------------------------------------------------------------------
@dataclass
class Recording:
    t: np.ndarray
    q: np.ndarray  # measured joint positions
    tau: np.ndarray  # measured joint torques (from iq)
    dq: np.ndarray | None = None  # measured velocities (if any)
    meta: dict = field(default_factory=dict)


def true_robot_scales(seed: int = 0, leg_spread: float = 0.1) -> dict:
    """Per-link mass/inertia scale of the "true" robot: +-leg_spread on every leg link."""
    rng = np.random.default_rng(seed)
    names = [f"{j}_link_{s}" for s in desc.SIDES for j in ("hip_yaw", "hip_pitch", "hip_roll", "knee_pitch",
                                                           "ankle_pitch")]
    return {n: float(1.0 + rng.choice([-1.0, 1.0]) * leg_spread) for n in names}


def simulate_hung(exc: FourierExcitation, duration: float, scales: dict | None = None, noise: bool = True,
                  seed: int = 0, kp: float = 30.0, kd: float = 1.0, robot: HungRobot | None = None) -> Recording:
    """Run the excitation on a fixed-base MuJoCo robot (torso welded at 1 m, self-collisions
    off) whose link masses and inertias are scaled by ``scales`` (the true robot)."""
    import mujoco

    robot = robot or HungRobot()
    spec = robot.robot.mj_spec()
    base = spec.body(desc.BASE_BODY)
    for j in list(base.joints):
        spec.delete(j)
    base.pos = [0.0, 0.0, 1.0]
    for key in list(spec.keys):
        spec.delete(key)
    for g in spec.geoms:
        g.contype, g.conaffinity = 0, 0
    m = spec.compile()
    d = mujoco.MjData(m)
    for name, k in (scales or {}).items():
        bid = m.body(name).id
        m.body_mass[bid] *= k
        m.body_inertia[bid] *= k
    n = desc.N_JOINTS
    m.actuator_biasprm[:n, :] = 0.0  # pure torque actuators: force = ctrl (saturated by MuJoCo)
    m.actuator_gainprm[:n, 0] = 1.0
    d.qpos[:n] = exc.q0
    mujoco.mj_forward(m, d)
    dt_ctrl = 0.001
    sub = max(1, int(round(dt_ctrl / m.opt.timestep)))
    steps = int(duration / dt_ctrl)
    rng = np.random.default_rng(seed)
    T, Q, TAU, DQ = np.zeros(steps), np.zeros((steps, n)), np.zeros((steps, n)), np.zeros((steps, n))
    for i in range(steps):
        t = i * dt_ctrl
        qd, dqd, ddqd = (x[0] for x in exc.evaluate(t))
        q, dq = d.qpos[:n].copy(), d.qvel[:n].copy()
        tau = robot.rnea(qd, dqd, ddqd) + robot.armature * ddqd + kp * (qd - q) + kd * (dqd - dq)
        d.ctrl[:n] = np.clip(tau, -desc.TORQUE_LIMIT, desc.TORQUE_LIMIT)
        # the sample: the state at t and the torque held over [t, t + dt] (as a BEAR reports it)
        T[i], Q[i], DQ[i], TAU[i] = d.time, q, dq, d.ctrl[:n]
        mujoco.mj_step(m, d, sub)
    if noise:
        res = 0.000383  # 14-bit encoder
        Q = np.round((Q + rng.normal(0, 0.0002, Q.shape)) / res) * res
        TAU = TAU + rng.normal(0, 0.03, TAU.shape)  # current-sense noise x K_t
    return Recording(T, Q, TAU, None, {"scales": scales or {}, "damping": m.dof_damping[:n].tolist()})


def prepare(rec: Recording, cutoff_hz: float = 8.0, decimate: int = 10, trim_s: float = 0.5):
    """Zero-phase Butterworth low-pass of q and tau, dq and ddq by central differences;
    trimmed at both ends (filter transients) and decimated."""
    from scipy.signal import butter, filtfilt

    dt = float(np.median(np.diff(rec.t)))
    b, a = butter(4, cutoff_hz * 2 * dt)
    q = filtfilt(b, a, rec.q, axis=0)
    tau = filtfilt(b, a, rec.tau, axis=0)
    dq = np.gradient(q, dt, axis=0)
    ddq = np.gradient(dq, dt, axis=0)
    i0 = int(trim_s / dt)
    sl = slice(i0, len(q) - i0, decimate)
    return rec.t[sl], q[sl], dq[sl], ddq[sl], tau[sl]


# --- estimation ----------------------------------------------------------------------------------------
@dataclass
class Identification:
    psi: np.ndarray  # 10 per link
    damping: np.ndarray  # viscous friction per joint [N m s/rad]
    rank: int
    condition: float  # of Gamma on the identifiable subspace
    solver: str
    status: str
    min_pseudo_inertia_eig: float


def identify(robot: HungRobot, q, dq, ddq, tau, lam: float = 1e-3, solver: str = "CLARABEL",
             fit_damping: bool = True) -> Identification:
    """Eq. (1): min ||Gamma psi - tau||^2 / N + lam sum_i D(J_i || J0_i), J_i >= 0, with
    D(J || J0) = -log det J + tr(J0^-1 J) (the log-det divergence up to constants)."""
    n = robot.n
    gamma = robot.stacked(q, dq, ddq)
    y = (tau - ddq * robot.armature).ravel()
    cols = [gamma]
    if fit_damping:
        cols.append(damping_columns(dq))
    basis, s = identifiable_basis(gamma)
    cond = float(s[0] / s[basis.shape[1] - 1])
    x, status = solve_regularised([(np.hstack(cols), y, 1.0)], robot.psi0, n if fit_damping else 0, lam, solver)
    psi_v = x[:10 * n]
    damp = x[10 * n:] if fit_damping else np.zeros(n)
    return Identification(psi_v, damp, basis.shape[1], cond, solver, status, min_pseudo_inertia_eig(psi_v))


def damping_columns(dq: np.ndarray) -> np.ndarray:
    """Rows of tau stacked sample by sample: the viscous term B dq as columns diag(dq)."""
    n = dq.shape[1]
    dmat = np.zeros((dq.shape[0] * n, n))
    for j in range(n):
        dmat[j::n, j] = dq[:, j]
    return dmat


def min_pseudo_inertia_eig(psi: np.ndarray) -> float:
    return float(min(np.linalg.eigvalsh(pseudo_inertia(psi[10 * i:10 * i + 10])).min()
                     for i in range(len(psi) // 10)))


def solve_regularised(blocks, psi0: np.ndarray, n_damping: int, lam: float, solver: str = "CLARABEL"):
    """min sum_b w_b ||A_b x - y_b||^2 / len(y_b) + lam sum_i D(J_i || J0_i) over x = (psi, damping),
    J_i the pseudo-inertia of link i, J_i >= 0, damping >= 0; each least-squares term through a
    thin QR (||A x - y||^2 = ||R x - Q^T y||^2 + const). Returns (x, solver status)."""
    import cvxpy as cp

    n_links = len(psi0) // 10
    x = cp.Variable(10 * n_links + n_damping)
    objective = 0
    for a, y, w in blocks:
        qm, rm = np.linalg.qr(a)
        objective = objective + (w / len(y)) * cp.sum_squares(rm @ x - qm.T @ y)
    psi = x[:10 * n_links]
    cons = []
    reg = 0
    for i in range(n_links):
        p = psi[10 * i:10 * i + 10]
        m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (p[k] for k in range(10))
        tr = 0.5 * (ixx + iyy + izz)
        j = cp.bmat([[tr - ixx, -ixy, -ixz, hx], [-ixy, tr - iyy, -iyz, hy], [-ixz, -iyz, tr - izz, hz],
                     [hx, hy, hz, m]])
        jv = cp.Variable((4, 4), PSD=True)
        cons.append(jv == j)
        j0_inv = np.linalg.inv(pseudo_inertia(psi0[10 * i:10 * i + 10]))
        reg = reg - cp.log_det(jv) + cp.trace(j0_inv @ jv)
    if n_damping:
        cons.append(x[10 * n_links:] >= 0.0)
    prob = cp.Problem(cp.Minimize(objective + lam * reg), cons)
    prob.solve(solver=solver)
    if x.value is None:
        raise RuntimeError(f"identification failed: {prob.status}")
    return np.asarray(x.value), str(prob.status)


def predict(robot: HungRobot, psi: np.ndarray, q, dq, ddq, damping=None) -> np.ndarray:
    tau = (robot.stacked(q, dq, ddq) @ psi).reshape(len(q), robot.n) + ddq * robot.armature
    if damping is not None:
        tau = tau + dq * damping
    return tau


def link_body(joint: str) -> str:
    """MJCF body moved by a leg joint: hip_roll_r -> hip_roll_link_r."""
    return f"{joint[:-2]}_link{joint[-2:]}"


def true_psi(robot: HungRobot, scales: dict) -> np.ndarray:
    """The true robot's parameters: mass and inertia scaled, CoM kept (so h and I scale too)."""
    psi = robot.psi0.copy()
    for i, name in enumerate(robot.link_names):
        psi[10 * i:10 * i + 10] *= scales.get(link_body(name), 1.0)
    return psi
