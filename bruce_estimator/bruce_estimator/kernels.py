"""The complementary filter's arithmetic, compiled with Numba (see bruce_common.fastmath): the
attitude step, the base translation step and the CoM/DCM. bruce_estimator.core keeps the logic (start-up,
contact debouncing and anchoring, which stance point is used) and Pinocchio's kinematics; these kernels
are called once per sample with the state's arrays and update them in place."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bruce_common.fastmath import exp3, finite


@njit(cache=True)
def attitude_step(R, gyro, bias, accel, acc_kin, compensate, gain, bias_gain, both_feet, still_rate, still_accel,
                  gate, g, dt, omega_body, angvel):
    """Gyro integration on SO(3) corrected towards the accelerometer's up direction (Mahony-style, with an
    integral gyro-bias term); the correction is skipped while |f| differs from g by more than ``gate``.
    ``compensate``: f minus the base acceleration (``acc_kin``, world frame) first. The bias is learnt only
    while the robot stands still: ``both_feet`` in contact, |gyro - bias| <= ``still_rate`` and |f| within
    ``still_accel`` of g. Returns (the new R, whether the robot stood still); writes omega_body (bias removed)
    and angvel (world) in place, and the bias."""
    for i in range(3):
        omega_body[i] = gyro[i] - bias[i]
    learn_bias = False
    if both_feet:
        w2 = omega_body[0] * omega_body[0] + omega_body[1] * omega_body[1] + omega_body[2] * omega_body[2]
        f_norm = math.sqrt(accel[0] * accel[0] + accel[1] * accel[1] + accel[2] * accel[2])
        learn_bias = w2 <= still_rate * still_rate and abs(f_norm - g) < still_accel
    fx, fy, fz = accel[0], accel[1], accel[2]
    if compensate:  # f - R^T a_kin
        fx -= R[0, 0] * acc_kin[0] + R[1, 0] * acc_kin[1] + R[2, 0] * acc_kin[2]
        fy -= R[0, 1] * acc_kin[0] + R[1, 1] * acc_kin[1] + R[2, 1] * acc_kin[2]
        fz -= R[0, 2] * acc_kin[0] + R[1, 2] * acc_kin[1] + R[2, 2] * acc_kin[2]
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    cx = cy = cz = 0.0
    if abs(norm - g) < gate and norm > 1e-6:
        mx, my, mz = fx / norm, fy / norm, fz / norm  # measured up, body frame
        px, py, pz = R[2, 0], R[2, 1], R[2, 2]  # predicted up = R^T e_z
        ex, ey, ez = my * pz - mz * py, mz * px - mx * pz, mx * py - my * px
        cx, cy, cz = gain * ex, gain * ey, gain * ez
        if learn_bias and bias_gain > 0.0 and dt > 0.0:
            bias[0] -= bias_gain * ex * dt
            bias[1] -= bias_gain * ey * dt
            bias[2] -= bias_gain * ez * dt
    Rn = R
    if dt > 0.0:
        w = np.empty(3)
        w[0], w[1], w[2] = (omega_body[0] + cx) * dt, (omega_body[1] + cy) * dt, (omega_body[2] + cz) * dt
        E = exp3(w)
        Rn = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                Rn[i, j] = R[i, 0] * E[0, j] + R[i, 1] * E[1, j] + R[i, 2] * E[2, j]
    for i in range(3):
        angvel[i] = Rn[i, 0] * omega_body[0] + Rn[i, 1] * omega_body[1] + Rn[i, 2] * omega_body[2]
    return Rn, learn_bias


@njit(cache=True)
def all_finite(q, dq, gyro, accel):
    """No NaN or inf in a sample's arrays."""
    return finite(q) and finite(dq) and finite(gyro) and finite(accel)


@njit(cache=True)
def propagate(pos, vel, R, accel, g, dt):
    """IMU propagation: p += v dt, v += (R f - g e_z) dt."""
    for i in range(3):
        pos[i] += vel[i] * dt
    for i in range(3):
        a = R[i, 0] * accel[0] + R[i, 1] * accel[1] + R[i, 2] * accel[2]
        if i == 2:
            a -= g
        vel[i] += a * dt


@njit(cache=True)
def kinematic_correction(pos, vel, R, omega_body, r, v_r, anchor, dt, velocity_gain, position_gain, slip_gate,
                         v_kin):
    """The pull towards the stance-leg kinematics: with the stance point r (base frame), its joint-induced
    velocity v_r and its anchor, v_kin = -R (w_b x r + v_r) and p_kin = anchor - R r; the velocity
    innovation is down-weighted by (gate / |e|)^2 beyond ``slip_gate`` (a sliding foot). Writes v_kin;
    returns 1 when the slip gate acted."""
    wx, wy, wz = omega_body[0], omega_body[1], omega_body[2]
    ux = wy * r[2] - wz * r[1] + v_r[0]
    uy = wz * r[0] - wx * r[2] + v_r[1]
    uz = wx * r[1] - wy * r[0] + v_r[2]
    for i in range(3):
        v_kin[i] = -(R[i, 0] * ux + R[i, 1] * uy + R[i, 2] * uz)
    kv = min(1.0, velocity_gain * dt) if dt > 0.0 else 1.0
    ex, ey, ez = v_kin[0] - vel[0], v_kin[1] - vel[1], v_kin[2] - vel[2]
    slipped = 0
    if slip_gate > 0.0 and dt > 0.0:
        n2 = ex * ex + ey * ey + ez * ez
        if n2 > slip_gate * slip_gate:
            kv *= slip_gate * slip_gate / n2
            slipped = 1
    kp = min(1.0, position_gain * dt) if dt > 0.0 else 1.0
    vel[0] += kv * ex
    vel[1] += kv * ey
    vel[2] += kv * ez
    for i in range(3):
        p_kin = anchor[i] - (R[i, 0] * r[0] + R[i, 1] * r[1] + R[i, 2] * r[2])
        pos[i] += kp * (p_kin - pos[i])
    return slipped


@njit(cache=True)
def translation_step(pos0, vel0, R, accel, g, dt, omega_body, pts_l, vel_l, i_l, anchor_l, pts_r, vel_r, i_r, anchor_r,
                     velocity_gain, position_gain, slip_gate, acc_kin, v_kin_prev, have_prev, tc, com_b, v_kin):
    """The base's translation step: IMU propagation from (pos0, vel0), then the pull towards the stance-leg
    kinematics (``kinematic_correction``) about the anchored stance point - the left foot's row ``i_l`` of its
    points, the right's ``i_r``, -1 where a foot anchors nothing, their mean when both do - and the low-passed
    kinematic base acceleration (``acc_kin``, time constant ``tc``, 0 = off; from the last kinematic velocity
    ``v_kin_prev`` when ``have_prev``; both updated in place). Returns (pos, vel: new arrays, 1 when the slip
    gate acted, whether ``v_kin_prev`` now holds a kinematic velocity, whether a stance point was used, the
    CoM's height above its anchor)."""
    pos, vel = pos0.copy(), vel0.copy()
    if dt > 0:
        propagate(pos, vel, R, accel, g, dt)
    if i_l < 0 and i_r < 0:
        return pos, vel, 0, False, False, 0.0
    r, v_r, anchor = np.empty(3), np.empty(3), np.empty(3)
    for i in range(3):
        if i_r < 0:
            r[i], v_r[i], anchor[i] = pts_l[i_l, i], vel_l[i_l, i], anchor_l[i]
        elif i_l < 0:
            r[i], v_r[i], anchor[i] = pts_r[i_r, i], vel_r[i_r, i], anchor_r[i]
        else:
            r[i] = 0.5 * (pts_l[i_l, i] + pts_r[i_r, i])
            v_r[i] = 0.5 * (vel_l[i_l, i] + vel_r[i_r, i])
            anchor[i] = 0.5 * (anchor_l[i] + anchor_r[i])
    slipped = kinematic_correction(pos, vel, R, omega_body, r, v_r, anchor, dt, velocity_gain, position_gain, slip_gate,
                                   v_kin)
    if tc > 0.0 and dt > 0:
        if have_prev:
            k = dt / (tc + dt)
            for i in range(3):
                acc_kin[i] += k * ((v_kin[i] - v_kin_prev[i]) / dt - acc_kin[i])
        for i in range(3):
            v_kin_prev[i] = v_kin[i]
        have_prev = True
    com_z = pos[2] + R[2, 0] * com_b[0] + R[2, 1] * com_b[1] + R[2, 2] * com_b[2]
    return pos, vel, slipped, have_prev, True, com_z - anchor[2]


@njit(cache=True)
def com_state(pos, vel, R, angvel, com_b, vcom_b, com_pos, com_vel):
    """The CoM from the base pose and its base-frame position and velocity: c = p + R c_b,
    c' = v + w x (R c_b) + R c_b'."""
    for i in range(3):
        com_pos[i] = pos[i] + R[i, 0] * com_b[0] + R[i, 1] * com_b[1] + R[i, 2] * com_b[2]
    rx, ry, rz = com_pos[0] - pos[0], com_pos[1] - pos[1], com_pos[2] - pos[2]
    wx, wy, wz = angvel[0], angvel[1], angvel[2]
    cross = (wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx)
    for i in range(3):
        com_vel[i] = vel[i] + cross[i] + R[i, 0] * vcom_b[0] + R[i, 1] * vcom_b[1] + R[i, 2] * vcom_b[2]


@njit(cache=True)
def com_dcm(pos, vel, R, angvel, com_b, vcom_b, com_height, g, L, use_L, mass):
    """The CoM (``com_state``), omega = sqrt(g / h) and the DCM xi = c + v / omega, with v = c' + (L x e_z) / (m h)
    when ``use_L`` (L the centroidal angular momentum, world frame), else c'. Returns (c, c', omega, xi): new
    arrays."""
    com_pos, com_vel = np.empty(3), np.empty(3)
    com_state(pos, vel, R, angvel, com_b, vcom_b, com_pos, com_vel)
    omega = math.sqrt(g / com_height)
    if use_L:
        k = 1.0 / (mass * com_height)
        vx, vy = com_vel[0] + k * L[1], com_vel[1] - k * L[0]
    else:
        vx, vy = com_vel[0], com_vel[1]
    dcm = np.empty(2)
    dcm[0], dcm[1] = com_pos[0] + vx / omega, com_pos[1] + vy / omega
    return com_pos, com_vel, omega, dcm


@njit(cache=True)
def foot_points(R, pos, vel6, offsets, pts, vel):
    """A foot's toe, heel and sole centre (rows 0, 1, 2 of ``pts``, ``vel``) from its ankle frame: the points at
    r = R o on the same rigid body, p = pos + r, v = v_ankle + w x r (all in the base frame here)."""
    wx, wy, wz = vel6[3], vel6[4], vel6[5]
    for k in range(2):
        o = offsets[k]
        for i in range(3):
            r_i = R[i, 0] * o[0] + R[i, 1] * o[1] + R[i, 2] * o[2]
            pts[k, i] = pos[i] + r_i
        rx, ry, rz = pts[k, 0] - pos[0], pts[k, 1] - pos[1], pts[k, 2] - pos[2]
        vel[k, 0] = vel6[0] + wy * rz - wz * ry
        vel[k, 1] = vel6[1] + wz * rx - wx * rz
        vel[k, 2] = vel6[2] + wx * ry - wy * rx
    for i in range(3):
        pts[2, i] = 0.5 * (pts[0, i] + pts[1, i])
        vel[2, i] = 0.5 * (vel[0, i] + vel[1, i])


def warm_up() -> None:
    """Compile (or load from the cache) every kernel of this module."""
    R, z3 = np.eye(3), np.zeros(3)
    attitude_step(R, z3, z3.copy(), np.array([0.0, 0.0, 9.81]), z3, False, 0.5, 0.05, True, 0.05, 0.5, 3.0, 9.81, 0.002,
                  z3.copy(), z3.copy())
    all_finite(z3, z3, z3, z3)
    propagate(z3.copy(), z3.copy(), R, z3, 9.81, 0.002)
    kinematic_correction(z3.copy(), z3.copy(), R, z3, z3, z3, z3, 0.002, 10.0, 20.0, 0.15, z3.copy())
    p33 = np.zeros((3, 3))
    translation_step(z3, z3, R, z3, 9.81, 0.002, z3, p33, p33, 2, z3, p33, p33, -1, z3, 10.0, 20.0, 0.15, z3.copy(),
                     z3.copy(), True, 0.05, z3, z3.copy())
    com_state(z3, z3, R, z3, z3, z3, z3.copy(), z3.copy())
    com_dcm(z3, z3, R, z3, z3, z3, 0.3, 9.81, z3, True, 4.0)
    foot_points(R, z3, np.zeros(6), np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((3, 3)))
