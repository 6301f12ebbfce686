"""Swing-leg inverse kinematics for the joint PD compensation of eq. (15). No rclpy.

Damped Newton steps on the five joints of one leg, the base held at its
estimated pose: the residual is the ankle position (3) and the foot's pitch
and yaw in the heading frame (2), the five-DoF leg's full task. Returns the
joint references q_ref and dq_ref = J^-1 (v_ref - base-induced velocity), v_ref the ankle's velocity and the
foot's yaw rate (the leg adds no pitch rate: the foot pitches with the body).
Pinocchio gives the Jacobian and the placement; the step's arithmetic is in
bruce_wbc.kernels.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from bruce_description import model as desc

from . import kernels as K
from .core import yaw_matrix

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class LegIK:
    def __init__(self, model, ankle_ids: dict, foot_offset: np.ndarray, iterations: int = 2, damping: float = 1e-4):
        self.model = model
        self.data = model.createData()
        self.ankle_ids = ankle_ids
        self.foot_offset = foot_offset  # ankle-frame rotation of a level foot facing +x
        self.iterations = iterations
        self.damping = damping
        self.cols = {s: 6 + sl.start for s, sl in desc.LEG_JOINTS.items()}  # first leg joint column in v
        self.qidx = {s: slice(7 + sl.start, 7 + sl.stop) for s, sl in desc.LEG_JOINTS.items()}  # leg joints in q
        self._limits = {side: (np.array(model.lowerPositionLimit[qi]), np.array(model.upperPositionLimit[qi]))
                        for side, qi in self.qidx.items()}
        self._previous: dict = {}
        self._last_side = None
        self._qk = np.zeros(model.nq)
        # the ankle placements: views of this data's frames, which updateFramePlacement fills in place
        self._rot = {s: self.data.oMf[fid].rotation for s, fid in ankle_ids.items()}
        self._pos = {s: self.data.oMf[fid].translation for s, fid in ankle_ids.items()}

    def heading_target(self, yaw: float) -> np.ndarray:
        """The ankle rotation of a level foot facing the heading ``yaw``."""
        return yaw_matrix(yaw).dot(self.foot_offset)

    def solve(self, q: np.ndarray, v: np.ndarray, side: str, p_ref: np.ndarray, v_ref: np.ndarray, yaw: float,
              yaw_rate: float = 0.0):
        m, d = self.model, self.data
        fid = self.ankle_ids[side]
        col, qi = self.cols[side], self.qidx[side]
        target_rot = self.heading_target(yaw)
        qk = self._qk
        qk[:] = q
        previous = self._previous.get(side) if side == self._last_side else None
        if previous is not None:  # warm start from the last solution of this swing: two Newton steps suffice
            qk[qi] = previous
        self._last_side = side
        lower, upper = self._limits[side]
        rot, pos = self._rot[side], self._pos[side]
        for _ in range(self.iterations):
            # one pass along the chain: the Jacobian call runs its forward kinematics
            J = pin.computeFrameJacobian(m, d, qk, fid, LWA)
            pin.updateFramePlacement(m, d, fid)  # into rot, pos
            qk[qi] = K.leg_ik_step(J, col, rot, pos, p_ref, target_rot, yaw, self.damping, qk[qi], lower, upper)
        q_leg = qk[qi].copy()
        self._previous[side] = q_leg
        # velocity reference: the leg joints' share of the ankle velocity
        J = pin.computeFrameJacobian(m, d, qk, fid, LWA)
        return q_leg.copy(), K.leg_ik_velocity(J, col, v, v_ref, yaw, yaw_rate, self.damping)

    def stance_velocity(self, q: np.ndarray, side: str, base_vel: np.ndarray, yaw: float) -> np.ndarray:
        """The stance leg's joint velocities that carry the base at ``base_vel`` (world frame, no rotation) over the
        foot at rest: the leg joints' share of a zero ankle velocity, the base moving at base_vel."""
        m, d = self.model, self.data
        fid, col = self.ankle_ids[side], self.cols[side]
        J = pin.computeFrameJacobian(m, d, q, fid, LWA)
        v = np.zeros(m.nv)
        rot = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()  # the free flyer's v is in the base frame
        v[0:3] = rot.T.dot(base_vel)
        return K.leg_ik_velocity(J, col, v, np.zeros(3), yaw, 0.0, self.damping)

    def reset(self) -> None:
        """Forget the warm starts (a new swing phase)."""
        self._previous.clear()
        self._last_side = None
