"""Motor space <-> joint space of BRUCE's legs, and iq <-> torque.

Right leg, motor positions b = (b1..b5) after the homing offsets (bruce_robot.md):
  hip yaw = -b1, hip pitch = (b2 - b3)/2, hip roll = -(b2 + b3)/2, knee = -b4, ankle = b4 + b5
The left leg flips the knee and ankle signs. q = A b, dq = A db; power balance gives
tau_motor = A^T tau_joint (and tau_joint = A^-T tau_motor), and iq = tau_motor / Kt.

The commanded joint stiffness and damping do not go through the BEAR's force-mode gains
(their output unit is not documented, see driver.py): the driver evaluates the joint PD
law itself and sends it, with the feed-forward, as one motor torque, i.e. as iq.
"""

from __future__ import annotations

import numpy as np

from bruce_description import model as desc

_RIGHT = np.array([
    [-1.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.5, -0.5, 0.0, 0.0],
    [0.0, -0.5, -0.5, 0.0, 0.0],
    [0.0, 0.0, 0.0, -1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0, 1.0],
])
_LEFT = _RIGHT * np.array([[1.0], [1.0], [1.0], [-1.0], [-1.0]])


class Transmission:
    """Joint order: desc.JOINT_NAMES (right leg, then left); motor order: ids 1..5 right
    (yaw, differential pair, knee, ankle), 6..10 left."""

    def __init__(self, homing_offsets=None, torque_constant: float = 0.35, i_max: float = 30.0,
                 i_margin: float = 0.1):
        n = desc.N_JOINTS
        self.A = np.zeros((n, n))
        self.A[:5, :5] = _RIGHT
        self.A[5:, 5:] = _LEFT
        self.A_inv = np.linalg.inv(self.A)
        self.offsets = np.zeros(n) if homing_offsets is None else np.asarray(homing_offsets, dtype=float)
        self.kt = torque_constant
        self.i_limit = i_max - i_margin

    # kinematics -----------------------------------------------------------------------------
    def joint_position(self, b: np.ndarray) -> np.ndarray:
        return self.A @ (np.asarray(b) - self.offsets)

    def motor_position(self, q: np.ndarray) -> np.ndarray:
        return self.A_inv @ np.asarray(q) + self.offsets

    def joint_velocity(self, db: np.ndarray) -> np.ndarray:
        return self.A @ np.asarray(db)

    def motor_velocity(self, dq: np.ndarray) -> np.ndarray:
        return self.A_inv @ np.asarray(dq)

    # statics ----------------------------------------------------------------------------------
    def motor_torque(self, tau: np.ndarray) -> np.ndarray:
        return self.A.T @ np.asarray(tau)

    def joint_torque(self, tau_m: np.ndarray) -> np.ndarray:
        return self.A_inv.T @ np.asarray(tau_m)

    # current -------------------------------------------------------------------------------------
    def iq(self, tau_m: np.ndarray) -> tuple[np.ndarray, int]:
        """Motor current for a motor torque, clamped below the limit; also how many clamped."""
        i = np.asarray(tau_m) / self.kt
        clamped = np.clip(i, -self.i_limit, self.i_limit)
        return clamped, int(np.count_nonzero(clamped != i))

    def motor_torque_from_iq(self, iq: np.ndarray) -> np.ndarray:
        return np.asarray(iq) * self.kt
