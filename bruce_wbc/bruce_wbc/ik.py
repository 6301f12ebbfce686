"""Swing-leg inverse kinematics for the joint PD compensation of eq. (15). No rclpy.

Damped Newton steps on the five joints of one leg, the base held at its
estimated pose: the residual is the ankle position (3) and the foot's pitch
and yaw in the heading frame (2), the five-DoF leg's full task. Returns the
joint references q_ref and dq_ref = J^-1 (v_ref - base-induced velocity).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class LegIK:
    def __init__(self, model, ankle_ids: dict, foot_offset: np.ndarray, iterations: int = 2, damping: float = 1e-4):
        self.model = model
        self.data = model.createData()
        self.ankle_ids = ankle_ids
        self.foot_offset = foot_offset  # ankle-frame rotation of a level foot facing +x
        self.iterations = iterations
        self.damping = damping
        self.cols = {"r": slice(6, 11), "l": slice(11, 16)}  # leg joints in v
        self.qidx = {"r": slice(7, 12), "l": slice(12, 17)}  # ... and in q
        self._previous: dict = {}
        self._last_side = None
        self._residual = np.zeros(5)
        self._jt = np.zeros((5, 5))
        self._eye = damping * np.eye(5)

    def solve(self, q: np.ndarray, v: np.ndarray, side: str, p_ref: np.ndarray, v_ref: np.ndarray, yaw: float):
        m, d = self.model, self.data
        fid = self.ankle_ids[side]
        cols, qi = self.cols[side], self.qidx[side]
        heading = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
        target_rot = heading @ self.foot_offset
        qk = q.copy()
        previous = self._previous.get(side) if side == self._last_side else None
        if previous is not None:  # warm start from the last solution of this swing: two Newton steps suffice
            qk[qi] = previous
        self._last_side = side
        lower, upper = m.lowerPositionLimit[qi], m.upperPositionLimit[qi]
        eye = self._eye
        for _ in range(self.iterations):
            # one pass along the leg's chain: the Jacobian call runs its forward kinematics
            J = pin.computeFrameJacobian(m, d, qk, fid, LWA)
            placement = pin.updateFramePlacement(m, d, fid)
            rot = placement.rotation
            err_ang = heading.T @ (rot @ pin.log3(rot.T @ target_rot))
            residual = self._residual
            residual[0:3] = p_ref - placement.translation
            residual[3:5] = err_ang[1:3]
            Jt = self._jt
            Jt[0:3] = J[0:3, cols]
            Jt[3:5] = (heading.T @ J[3:6, cols])[1:3]
            dq = np.linalg.solve(Jt.T @ Jt + eye, Jt.T @ residual)
            qk[qi] = np.clip(qk[qi] + dq, lower, upper)
        self._previous[side] = qk[qi].copy()
        # velocity reference: the leg joints' share of the ankle velocity
        J = pin.computeFrameJacobian(m, d, qk, fid, LWA)
        Jt[0:3] = J[0:3, cols]
        Jt[3:5] = (heading.T @ J[3:6, cols])[1:3]
        rhs = self._residual
        rhs[0:3] = v_ref - J[0:3, 0:6] @ v[0:6]
        rhs[3:5] = 0.0
        dq_ref = np.linalg.solve(Jt.T @ Jt + eye, Jt.T @ rhs)
        return qk[qi].copy(), dq_ref

    def reset(self) -> None:
        """Forget the warm starts (a new swing phase)."""
        self._previous.clear()
        self._last_side = None
