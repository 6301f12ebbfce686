"""The whole-body controller's arithmetic, compiled with Numba (see bruce_common.fastmath).

One kernel per task block (writing its rows of the stacked task: Jacobian, drift dJ v, desired
acceleration, weight), one that builds the QP of eq. (8) from the stack, one for the torques of
eq. (10), and the swing-leg IK step of eq. (15). The Python side (bruce_wbc.core, bruce_wbc.ik)
gathers Pinocchio's outputs and calls these; the laws they implement are tested against independent
numpy code and finite differences (tests/test_wbc.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bruce_common.fastmath import log3, matmul, matvec, quat_wxyz, solve_spd, yaw_rotation


@njit(cache=True)
def linear_momentum_task(J, drift, a_des, w, Ag, dAg_v, com, vcom, mass, com_ref, vel_ref, acc_ff, kp, kd, weight):
    """d/dt (m c') = A_g[0:3] qdd + dA_g v [0:3] -> m (a_ff + Kp (c_ref - c) + Kd (c'_ref - c')); a NaN in
    c_ref switches the position feedback of that axis off."""
    for i in range(3):
        J[i, :] = Ag[i, :]
        drift[i] = dAg_v[i]
        a = kd[i] * (vel_ref[i] - vcom[i]) + acc_ff[i]
        if com_ref[i] == com_ref[i]:
            a += kp[i] * (com_ref[i] - com[i])
        a_des[i] = mass * a
        w[i] = weight[i]


@njit(cache=True)
def angular_momentum_task(J, drift, a_des, w, Ag, dAg_v, hg, kd, weight):
    """Centroidal angular momentum damped to zero (13): dk/dt = -Kd k."""
    for i in range(3):
        J[i, :] = Ag[3 + i, :]
        drift[i] = dAg_v[3 + i]
        a_des[i] = -kd[i] * hg[3 + i]
        w[i] = weight[i]


@njit(cache=True)
def orientation_task(J, drift, a_des, w, J6, drift6, vel6, R, R_ref, kp, kd, weight):
    """Orientation in the world frame (9b): Kp R Log(R^T R_ref) - Kd omega (angular rows of a frame)."""
    e = matvec(R, log3(matmul(R.T, R_ref)))
    for i in range(3):
        J[i, :] = J6[3 + i, :]
        drift[i] = drift6[3 + i]
        a_des[i] = kp[i] * e[i] - kd[i] * vel6[3 + i]
        w[i] = weight[i]


@njit(cache=True)
def contact_task(J, drift, a_des, w, Jc, drift_c, stance_l, stance_r, weight):
    """Zero acceleration of the contact points (12): rows per point (left toe, heel, right toe, heel),
    weighted only on a stance foot."""
    n = Jc.shape[0]
    for r in range(n):
        J[r, :] = Jc[r, :]
        drift[r] = drift_c[r]
        a_des[r] = 0.0
        on = stance_l if r < n // 2 else stance_r
        w[r] = weight[r % 3] if on else 0.0


@njit(cache=True)
def swing_position_task(J, drift, a_des, w, J6, drift6, vel6, pos, p_ref, v_ref, a_ref, kp, kd, weight):
    """The swing ankle on its trajectory: a_ref + Kp (p_ref - p) + Kd (v_ref - v)."""
    for i in range(3):
        J[i, :] = J6[i, :]
        drift[i] = drift6[i]
        a_des[i] = a_ref[i] + kp[i] * (p_ref[i] - pos[i]) + kd[i] * (v_ref[i] - vel6[i])
        w[i] = weight[i]


@njit(cache=True)
def swing_orientation_task(J, drift, a_des, w, J6, drift6, vel6, R, foot_offset, yaw, yaw_rate, yaw_acc, kp, kd,
                           weight):
    """The swing foot level (pitch) and on the reference yaw (its rate and acceleration too), in the heading frame
    (roll unused)."""
    Hd = yaw_rotation(yaw)
    target = matmul(Hd, foot_offset)
    e = matvec(Hd.T, matvec(R, log3(matmul(R.T, target))))
    wh = matvec(Hd.T, vel6[3:6])
    Jh = matmul(Hd.T, J6[3:6, :])
    dh = matvec(Hd.T, drift6[3:6])
    for i in range(3):
        J[i, :] = Jh[i, :]
        drift[i] = dh[i]
        a_des[i] = kp[i] * e[i] - kd[i] * wh[i]
        w[i] = weight[i]
    a_des[2] += kd[2] * yaw_rate + yaw_acc


@njit(cache=True)
def base_state(q, J_base, vel_base, base_pos, R, q_joints, linvel, angvel):
    """The configuration q = (base position, base quaternion x, y, z, w, joints) from a world-frame base pose
    (bruce_common.fastmath.quat_wxyz), and the torso's LOCAL_WORLD_ALIGNED Jacobian blocks [R 0; 0 R] and twist
    (linvel, angvel)."""
    quat = quat_wxyz(R)
    for i in range(3):
        q[i] = base_pos[i]
        q[3 + i] = quat[1 + i]
        vel_base[i] = linvel[i]
        vel_base[3 + i] = angvel[i]
        for j in range(3):
            J_base[i, j] = R[i, j]
            J_base[3 + i, 3 + j] = R[i, j]
    q[6] = quat[0]
    for i in range(q_joints.shape[0]):
        q[7 + i] = q_joints[i]


@njit(cache=True)
def foot_points(Jc, drift_c, row0, J6, drift6, vel6, R, offsets):
    """The contact points of one foot from its ankle frame (LOCAL_WORLD_ALIGNED): a point at r = R o on the same
    body has J_p = J_lin - [r]x J_ang and the classical drift a_p = a + alpha x r + w x (w x r) (rigid body),
    so one Jacobian and one drift per foot give all its points. Rows row0.. of Jc and drift_c, 3 per point."""
    wx, wy, wz = vel6[3], vel6[4], vel6[5]
    ax, ay, az = drift6[3], drift6[4], drift6[5]
    nv = J6.shape[1]
    for k in range(offsets.shape[0]):
        o = offsets[k]
        rx = R[0, 0] * o[0] + R[0, 1] * o[1] + R[0, 2] * o[2]
        ry = R[1, 0] * o[0] + R[1, 1] * o[1] + R[1, 2] * o[2]
        rz = R[2, 0] * o[0] + R[2, 1] * o[1] + R[2, 2] * o[2]
        r0 = row0 + 3 * k
        for c in range(nv):
            j0, j1, j2 = J6[3, c], J6[4, c], J6[5, c]
            Jc[r0, c] = J6[0, c] + rz * j1 - ry * j2
            Jc[r0 + 1, c] = J6[1, c] - rz * j0 + rx * j2
            Jc[r0 + 2, c] = J6[2, c] + ry * j0 - rx * j1
        # w x r, then w x (w x r)
        ux, uy, uz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
        drift_c[r0] = drift6[0] + (ay * rz - az * ry) + (wy * uz - wz * uy)
        drift_c[r0 + 1] = drift6[1] + (az * rx - ax * rz) + (wz * ux - wx * uz)
        drift_c[r0 + 2] = drift6[2] + (ax * ry - ay * rx) + (wx * uy - wy * ux)


@njit(cache=True)
def task_off(w):
    for i in range(w.shape[0]):
        w[i] = 0.0


@njit(cache=True)
def build_qp(H, g, A, lo, hi, J, drift, a_des, w, reg_qdd, M, nle, Jc, stance_l, stance_r, f_min, f_max):
    """Eq. (8): H[:nv, :nv] = 2 (J^T W J + W_qdd), g[:nv] = 2 J^T W (drift - a_des) (the force block of H
    is constant); the floating-base rows (8b) and each contact point's normal-force bounds (11)."""
    nv = J.shape[1]
    rows = J.shape[0]
    for a in range(nv):
        s = 0.0
        for r in range(rows):
            s += J[r, a] * w[r] * (drift[r] - a_des[r])
        g[a] = 2.0 * s
        for b in range(a, nv):
            s = 0.0
            for r in range(rows):
                s += J[r, a] * w[r] * J[r, b]
            H[a, b] = 2.0 * s
            H[b, a] = 2.0 * s
        H[a, a] += 2.0 * reg_qdd
    nf = Jc.shape[0]
    for i in range(6):
        for j in range(nv):
            A[i, j] = M[i, j]
        for j in range(nf):
            A[i, nv + j] = -Jc[j, i]
        lo[i] = -nle[i]
        hi[i] = -nle[i]
    npts = nf // 3
    for j in range(npts):
        r = 6 + 5 * j + 4
        on = stance_l if j < npts // 2 else stance_r
        lo[r] = f_min if on else 0.0
        hi[r] = f_max if on else 0.0


@njit(cache=True)
def joint_torques(tau, M, nle, Jc, x, limit):
    """Eq. (10) on every row: M qdd + nle - Jc^T f; the joint rows clamped to +-limit into ``tau``; returns
    the largest floating-base residual (the first six rows, zero when (8b) holds)."""
    nv = M.shape[0]
    nf = Jc.shape[0]
    residual = 0.0
    for i in range(nv):
        s = nle[i]
        for j in range(nv):
            s += M[i, j] * x[j]
        for j in range(nf):
            s -= Jc[j, i] * x[nv + j]
        if i < 6:
            residual = max(residual, abs(s))
        else:
            tau[i - 6] = min(limit, max(-limit, s))
    return residual


@njit(cache=True)
def leg_ik_step(J6, cols0, R, pos, p_ref, target_rot, yaw, damping, q_leg, lower, upper):
    """One damped Newton step on the five leg joints for the ankle position and the foot's pitch and
    yaw in the heading frame; returns the new leg joints, clamped to the limits."""
    Hd = yaw_rotation(yaw)
    e_ang = matvec(Hd.T, matvec(R, log3(matmul(R.T, target_rot))))
    Jt = np.empty((5, 5))
    r = np.empty(5)
    Jang = matmul(Hd.T, J6[3:6, cols0:cols0 + 5])
    for i in range(3):
        Jt[i, :] = J6[i, cols0:cols0 + 5]
        r[i] = p_ref[i] - pos[i]
    Jt[3, :] = Jang[1, :]
    Jt[4, :] = Jang[2, :]
    r[3], r[4] = e_ang[1], e_ang[2]
    N = matmul(Jt.T, Jt)
    for i in range(5):
        N[i, i] += damping
    dq = solve_spd(N, matvec(Jt.T, r))
    out = np.empty(5)
    for i in range(5):
        out[i] = min(upper[i], max(lower[i], q_leg[i] + dq[i]))
    return out


@njit(cache=True)
def leg_ik_velocity(J6, cols0, v, v_ref, yaw, yaw_rate, damping):
    """The leg joints' share of the ankle's reference velocity and of the foot's reference yaw rate in the heading
    frame, the base's contribution removed from both; the leg adds no pitch rate (the foot pitches with the body:
    the swing foot's pitch is compliant for blind walking; damping it level in the world instead walked the 2 cm
    slats on 4 of 10 seeds against 9, session 14)."""
    Hd = yaw_rotation(yaw)
    Jt = np.empty((5, 5))
    r = np.zeros(5)
    Jang = matmul(Hd.T, J6[3:6, cols0:cols0 + 5])
    base_ang = np.zeros(3)  # the foot's angular velocity that the base's motion alone gives, world frame
    for i in range(3):
        for j in range(6):
            base_ang[i] += J6[3 + i, j] * v[j]
    base_h = matvec(Hd.T, base_ang)
    r[4] = yaw_rate - base_h[2]
    for i in range(3):
        Jt[i, :] = J6[i, cols0:cols0 + 5]
        s = v_ref[i]
        for j in range(6):
            s -= J6[i, j] * v[j]
        r[i] = s
    Jt[3, :] = Jang[1, :]
    Jt[4, :] = Jang[2, :]
    N = matmul(Jt.T, Jt)
    for i in range(5):
        N[i, i] += damping
    return solve_spd(N, matvec(Jt.T, r))


def warm_up() -> None:
    """Compile (or load from the cache) every kernel of this module."""
    nv, rows = 16, 27
    J, drift, a_des, w = np.zeros((rows, nv)), np.zeros(rows), np.zeros(rows), np.zeros(rows)
    e3, m6, m3 = np.ones(3), np.zeros((6, nv)), np.eye(3)
    linear_momentum_task(J[0:3], drift[0:3], a_des[0:3], w[0:3], m6, np.zeros(6), e3, e3, 4.0, e3, e3, e3, e3,
                         e3, e3)
    angular_momentum_task(J[3:6], drift[3:6], a_des[3:6], w[3:6], m6, np.zeros(6), np.zeros(6), e3, e3)
    orientation_task(J[6:9], drift[6:9], a_des[6:9], w[6:9], m6, np.zeros(6), np.zeros(6), m3, m3, e3, e3, e3)
    contact_task(J[9:21], drift[9:21], a_des[9:21], w[9:21], np.zeros((12, nv)), np.zeros(12), True, False, e3)
    swing_position_task(J[21:24], drift[21:24], a_des[21:24], w[21:24], m6, np.zeros(6), np.zeros(6), e3, e3, e3,
                        e3, e3, e3, e3)
    swing_orientation_task(J[24:27], drift[24:27], a_des[24:27], w[24:27], m6, np.zeros(6), np.zeros(6), m3, m3,
                           0.1, 0.0, 0.0, e3, e3, e3)
    task_off(w[24:27])
    base_state(np.zeros(nv + 1), np.zeros((6, nv)), np.zeros(6), e3, m3, np.zeros(nv - 6), e3, e3)
    foot_points(np.zeros((12, nv)), np.zeros(12), 0, m6, np.zeros(6), np.zeros(6), m3, np.zeros((2, 3)))
    n, m = nv + 12, 26
    H, g, A, lo, hi = np.zeros((n, n)), np.zeros(n), np.zeros((m, n)), np.zeros(m), np.zeros(m)
    build_qp(H, g, A, lo, hi, J, drift, a_des, w, 1e-4, np.eye(nv), np.zeros(nv), np.zeros((12, nv)), True, True,
             1.0, 100.0)
    joint_torques(np.zeros(10), np.eye(nv), np.zeros(nv), np.zeros((12, nv)), np.zeros(n), 10.5)
    lim = np.ones(5)
    leg_ik_step(m6, 6, m3, e3, e3, m3, 0.1, 1e-4, np.zeros(5), -lim, lim)
    leg_ik_velocity(m6, 6, np.zeros(nv), e3, 0.1, 0.0, 1e-4)
    _ = math.pi
