"""Task references while walking, from the footstep plan (paper V-E, V-F). No rclpy.

Per tick: the stance foot carries the contact task and the force bounds, the
swing foot follows a regenerated swing trajectory to the planned foothold at
the adapted step end, the CoM height is held above the stance foot, the
horizontal CoM velocity is tracked loosely, the torso is kept level at the
commanded heading (the heading at the walk start plus the integrated yaw-rate
command, held within `heading_error_max` of the measured one), so that yaw
drift from foot slip and swing reaction torques is corrected, not accumulated.
"""

from __future__ import annotations

import math

import numpy as np

from bruce_common.lipm import DragLipm
from bruce_common.params import ParamValues

from .core import WbcReference
from .swing import SwingTrajectory

SIDE = {0: "l", 1: "r"}  # FootstepPlan stance codes


class WalkingReference:
    def __init__(self, p: ParamValues, sole_to_ankle: float, foot_offset: np.ndarray):
        self.p = p
        # the ankle frame's rotation of a level foot facing +x (the foot's yaw from its ankle rotation)
        self.foot_offset = np.asarray(foot_offset, dtype=float)
        self.swing = SwingTrajectory(p.swing_apex_height, p.swing_apex_time, p.swing_landing_offset,
                                     p.swing_late_descent_speed, p.swing_landing_speed,
                                     p.swing_late_descent_accel)
        self.sole_to_ankle = sole_to_ankle  # ankle x offset from the sole centre in the foot frame [m]
        self.lipm = DragLipm(p.lipm_drag)
        self.phase_start = None
        self.heading_ref = None
        self.t_last = None

    def reset(self) -> None:
        """A new walk: the heading reference restarts from the measured heading."""
        self.heading_ref = None
        self.phase_start = None

    def _heading(self, t: float, heading: float, yaw_rate: float) -> float:
        if self.heading_ref is None:
            self.heading_ref = heading
        else:
            self.heading_ref += yaw_rate * (t - self.t_last)
        self.t_last = t
        lim = self.p.heading_error_max
        err = math.remainder(self.heading_ref - heading, math.tau)
        if abs(err) > lim:
            self.heading_ref = heading + math.copysign(lim, err)
        return self.heading_ref

    def foot_yaw(self, ankle_rot: np.ndarray) -> float:
        """The yaw of a foot from its ankle frame's rotation [rad]."""
        m = ankle_rot.dot(self.foot_offset.T)
        return math.atan2(float(m[1, 0]), float(m[0, 0]))

    @staticmethod
    def landing_yaw(t: float, t_end: float, heading_ref: float, yaw_rate_cmd: float) -> float:
        """The swing foot's yaw at touchdown: the heading reference at the step's end T* [rad]. (Landing it half a
        nominal step's turn further, the stance hip's yaw centred on its travel, was measured: turning in place
        at 0.5 rad/s drifted 0.017 m/s against 0.015, at 1.0 rad/s 0.026 against 0.025; in-process, seeds 0-2, the
        paper's LIPM, session 14.)"""
        return heading_ref + yaw_rate_cmd * max(t_end - t, 0.0)

    def reference(self, t: float, plan, ankles: dict, ankle_rots: dict, heading: float, com_vel_cmd: np.ndarray,
                  yaw_rate_cmd: float = 0.0, com: np.ndarray | None = None,
                  contact: dict | None = None) -> WbcReference:
        """``ankles``, ``ankle_rots``: the ankles' positions and rotations (the swing foot's references start from
        its own position and yaw at lift-off)."""
        stance = SIDE[plan.stance]
        swing = "r" if stance == "l" else "l"
        h = self._heading(t, heading, yaw_rate_cmd)
        if self.phase_start is None or abs(plan.phase_start - self.phase_start) > 1e-9:
            self.phase_start = plan.phase_start
            self.swing.start(plan.phase_start, ankles[swing], yaw=self.foot_yaw(ankle_rots[swing]))
        foothold = plan.footholds[0]
        t_end = plan.phase_start + plan.duration
        yaw_land = self.landing_yaw(t, t_end, h, yaw_rate_cmd)
        # the foothold is the pivot: the sole centre lands foothold_cop_offset ahead of it, along the landing yaw
        k = self.sole_to_ankle + self.p.foothold_cop_offset
        target_xy = (float(foothold[0]) + k * math.cos(yaw_land), float(foothold[1]) + k * math.sin(yaw_land))
        self.swing.update_plan(t, target_xy, t_end, float(ankles[stance][2]), yaw_land)
        if contact is not None and contact.get(swing):
            self.swing.touch(t, float(ankles[swing][2]))  # past T*: the late descent stops where it touched
        p_ref, v_ref, a_ref = self.swing.evaluate(t)
        yaw, yaw_rate, yaw_acc = self.swing.evaluate_yaw(t)
        ch, sh = math.cos(h), math.sin(h)
        level = np.array([[ch, -sh, 0.0], [sh, ch, 0.0], [0.0, 0.0, 1.0]])
        com_ref = np.array([math.nan, math.nan, float(plan.stance_foot[2]) + self.p.stand_com_height])
        acc_ff = None
        k_ff = self.p.lipm_feedforward
        if com is not None and k_ff > 0.0:  # the LIPM's CoM acceleration about the planned stance point (gravity's:
            w2 = self.lipm.omega(float(plan.omega)) ** 2  # omega^2, the drag is the stance joints' own, not asked)
            sf = plan.stance_foot
            acc_ff = np.array([k_ff * w2 * (com[0] - sf[0]), k_ff * w2 * (com[1] - sf[1]), 0.0])
        return WbcReference(com_ref, np.array([com_vel_cmd[0], com_vel_cmd[1], 0.0]), level,
                            {stance: True, swing: False}, {swing: (p_ref, v_ref, a_ref)}, {swing: yaw}, acc_ff,
                            {swing: (yaw_rate, yaw_acc)})
