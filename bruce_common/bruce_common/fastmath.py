"""Small rotation and linear-algebra kernels compiled with Numba (the paper's choice for BRUCE's
kinematics, dynamics and estimation), shared by the estimator, the whole-body controller and the IK.

The 1 kHz loops are Python around 10-30 us of Pinocchio and QP; each small numpy call costs 0.5-10 us
here, so a tick of ~40 small operations costs more in call overhead than in arithmetic. These kernels
do the 3-vector and 3x3 arithmetic in one compiled call each. ``cache=True`` keeps the machine code
beside the source (__pycache__); `scripts/setup.sh` compiles them once (``warm_up``), so no node
compiles at its first tick.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

SMALL_ANGLE = 1e-6  # below this the log's series expansion is used [rad]
NEAR_PI = 1e-3  # within this of pi the log is taken from the symmetric part [rad]


@njit(cache=True)
def log3(R):
    """Log of a rotation matrix: the rotation vector w with exp([w]x) = R (|w| <= pi)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    c = min(1.0, max(-1.0, 0.5 * (tr - 1.0)))
    theta = math.acos(c)
    vx, vy, vz = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    out = np.empty(3)
    if theta < SMALL_ANGLE:
        k = 0.5 + theta * theta / 12.0
        out[0], out[1], out[2] = k * vx, k * vy, k * vz
    elif theta < math.pi - NEAR_PI:
        k = 0.5 * theta / math.sin(theta)
        out[0], out[1], out[2] = k * vx, k * vy, k * vz
    else:  # near pi: the axis from the diagonal, its sign from the skew part
        d = 1.0 - c
        for i in range(3):
            out[i] = theta * math.sqrt(max(0.0, (R[i, i] - c) / d))
        if vx < 0.0:
            out[0] = -out[0]
        if vy < 0.0:
            out[1] = -out[1]
        if vz < 0.0:
            out[2] = -out[2]
    return out


@njit(cache=True)
def exp3(w):
    """Rotation matrix exp([w]x) (Rodrigues)."""
    theta2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    theta = math.sqrt(theta2)
    if theta < SMALL_ANGLE:
        a, b = 1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta2
    x, y, z = w[0], w[1], w[2]
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - b * (y * y + z * z)
    R[0, 1] = -a * z + b * x * y
    R[0, 2] = a * y + b * x * z
    R[1, 0] = a * z + b * x * y
    R[1, 1] = 1.0 - b * (x * x + z * z)
    R[1, 2] = -a * x + b * y * z
    R[2, 0] = -a * y + b * x * z
    R[2, 1] = a * x + b * y * z
    R[2, 2] = 1.0 - b * (x * x + y * y)
    return R


@njit(cache=True)
def yaw_rotation(yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.zeros((3, 3))
    R[0, 0], R[0, 1], R[1, 0], R[1, 1], R[2, 2] = c, -s, s, c, 1.0
    return R


@njit(cache=True)
def matmul(A, B):
    """A B for small matrices of any memory layout (numba's @ wants contiguous operands)."""
    n, k = A.shape
    m = B.shape[1]
    C = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for r in range(k):
                s += A[i, r] * B[r, j]
            C[i, j] = s
    return C


@njit(cache=True)
def matvec(A, x):
    n, k = A.shape
    y = np.zeros(n)
    for i in range(n):
        s = 0.0
        for r in range(k):
            s += A[i, r] * x[r]
        y[i] = s
    return y


@njit(cache=True)
def solve_spd(A, b):
    """x with A x = b for a small symmetric positive definite A (Cholesky, no pivoting)."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    y = np.empty(n)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x


@njit(cache=True)
def quat_wxyz(R):
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method), w >= 0."""
    r00, r01, r02 = R[0, 0], R[0, 1], R[0, 2]
    r10, r11, r12 = R[1, 0], R[1, 1], R[1, 2]
    r20, r21, r22 = R[2, 0], R[2, 1], R[2, 2]
    tr = r00 + r11 + r22
    q = np.empty(4)
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q[0], q[1], q[2], q[3] = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q[0], q[1], q[2], q[3] = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q[0], q[1], q[2], q[3] = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q[0], q[1], q[2], q[3] = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    if q[0] < 0.0:
        for i in range(4):
            q[i] = -q[i]
    return q


@njit(cache=True)
def finite(a):
    """No NaN or inf in the array."""
    for v in a.flat:
        if not math.isfinite(v):
            return False
    return True


@njit(cache=True)
def state_finite(base_pos, base_rot, linvel, angvel, q, dq, com_pos, com_vel, dcm):
    """No NaN or inf in a state estimate's arrays (bruce_description.state.well_formed)."""
    return (finite(base_pos) and finite(base_rot) and finite(linvel) and finite(angvel) and finite(q)
            and finite(dq) and finite(com_pos) and finite(com_vel) and finite(dcm))


def warm_up() -> None:
    """Compile (or load from the cache) every kernel of this module."""
    R = exp3(np.array([0.1, -0.2, 0.3]))
    log3(R)
    yaw_rotation(0.3)
    matmul(R, R.T)
    matvec(R.T, np.ones(3))
    solve_spd(np.eye(3) * 2.0, np.ones(3))
    z3 = np.zeros(3)
    state_finite(z3, R, z3, z3, np.zeros(10), np.zeros(10), z3, z3, np.zeros(2))
    quat_wxyz(R)
