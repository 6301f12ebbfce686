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
    def __init__(self, model, ankle_ids: dict, foot_offset: np.ndarray, iterations: int = 4, damping: float = 1e-4):
        self.model = model
        self.data = model.createData()
        self.ankle_ids = ankle_ids
        self.foot_offset = foot_offset  # ankle-frame rotation of a level foot facing +x
        self.iterations = iterations
        self.damping = damping
        self.cols = {"r": slice(6, 11), "l": slice(11, 16)}  # leg joints in v
        self.qidx = {"r": slice(7, 12), "l": slice(12, 17)}  # ... and in q

    def solve(self, q: np.ndarray, v: np.ndarray, side: str, p_ref: np.ndarray, v_ref: np.ndarray, yaw: float):
        m, d = self.model, self.data
        fid = self.ankle_ids[side]
        cols, qi = self.cols[side], self.qidx[side]
        heading = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
        target_rot = heading @ self.foot_offset
        qk = q.copy()
        lower, upper = m.lowerPositionLimit[qi], m.upperPositionLimit[qi]
        for _ in range(self.iterations):
            pin.forwardKinematics(m, d, qk)
            pin.updateFramePlacements(m, d)
            placement = d.oMf[fid]
            rot = placement.rotation
            err_ang = heading.T @ (rot @ pin.log3(rot.T @ target_rot))
            residual = np.r_[p_ref - placement.translation, err_ang[1:3]]
            J = pin.computeFrameJacobian(m, d, qk, fid, LWA)
            Jt = np.vstack([J[0:3, cols], (heading.T @ J[3:6, cols])[1:3]])
            dq = np.linalg.solve(Jt.T @ Jt + self.damping * np.eye(5), Jt.T @ residual)
            qk[qi] = np.clip(qk[qi] + dq, lower, upper)
        # velocity reference: the leg joints' share of the ankle velocity
        J = pin.computeFrameJacobian(m, d, qk, fid, LWA)
        Jt = np.vstack([J[0:3, cols], (heading.T @ J[3:6, cols])[1:3]])
        v_base = np.r_[J[0:3, 0:6] @ v[0:6], np.zeros(2)]
        dq_ref = np.linalg.solve(Jt.T @ Jt + self.damping * np.eye(5), Jt.T @ (np.r_[v_ref, 0.0, 0.0] - v_base))
        return qk[qi].copy(), dq_ref
