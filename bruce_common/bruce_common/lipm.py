"""The LIPM with a drag on the CoM, the model the planner plans with (no rclpy).

While walking, the stance joints are damped around rest (bruce_wbc's ``joint_kd``, sent with the torques, outside
the QP). Over the stance foot that is a drag on the body: a joint velocity dq = S v carries the base at v, so the
damping's torque -kd dq does the work of a force -kd S^T S v on it, beta = kd S^T S / m per unit mass
(``scripts/stance_drag.py`` computes it from the model). The CoM then obeys, per horizontal axis a,

    c_a'' = omega^2 (c_a - p_a) - beta_a c_a'

Its divergent component and its rate are

    xi_a = c_a + c_a' / (lam_a + beta_a),   xi_a' = lam_a (xi_a - p_a),   lam_a^2 + beta_a lam_a = omega^2

(lam_a the positive root). beta = 0 is the paper's LIPM: lam = omega, xi = c + c'/omega. The planner's QP has one
rate for both axes (its timing variable e^(lam T) is shared): the rate of the axes' mean drag, within 0.7 % of
either axis's at the default drag.
"""

from __future__ import annotations

import math

import numpy as np


def divergence_rate(omega: float, beta: float) -> float:
    """lam: the positive root of lam^2 + beta lam = omega^2 [1/s]."""
    return 0.5 * (math.sqrt(beta * beta + 4.0 * omega * omega) - beta)


class DragLipm:
    """``beta``: the drag per unit mass [1/s] along the heading and across it (the robot's x and y)."""

    def __init__(self, beta):
        self.beta = np.asarray(beta, dtype=float)
        self.beta_mean = float(self.beta.mean())
        self.on = bool(np.any(self.beta != 0.0))
        self._omega, self._f = math.nan, (1.0, 1.0)  # the last omega of dcm() and its per-axis factors

    def rate(self, omega: float) -> float:
        """The divergence rate the planner plans with (the mean drag's) [1/s]."""
        return divergence_rate(omega, self.beta_mean) if self.on else omega

    def omega(self, rate: float) -> float:
        """The pendulum's omega = sqrt(g / c_z) back from a plan's rate: sqrt(lam (lam + beta))."""
        return math.sqrt(rate * (rate + self.beta_mean)) if self.on else rate

    def dcm(self, com_xy, dcm_lipm_xy, omega: float, heading: float) -> np.ndarray:
        """The divergent component xi = c + c'/(lam + beta) per axis of the heading frame, from the estimator's
        LIPM one (c + c'/omega, whatever velocity it uses for c': its angular-momentum form too). On every
        replan: Python floats, the per-axis factors omega / (lam + beta) kept for the last omega."""
        if not self.on:
            return np.asarray(dcm_lipm_xy[:2], dtype=float)
        omega = float(omega)
        if omega != self._omega:
            bx, by = float(self.beta[0]), float(self.beta[1])
            self._f = (omega / (divergence_rate(omega, bx) + bx), omega / (divergence_rate(omega, by) + by))
            self._omega = omega
        fx, fy = self._f
        cx, cy = float(com_xy[0]), float(com_xy[1])
        dx, dy = float(dcm_lipm_xy[0]) - cx, float(dcm_lipm_xy[1]) - cy  # c' / omega
        ch, sh = math.cos(heading), math.sin(heading)
        along, across = (ch * dx + sh * dy) * fx, (-sh * dx + ch * dy) * fy
        return np.array([cx + (ch * along - sh * across), cy + (sh * along + ch * across)])
