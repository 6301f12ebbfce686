"""One planner tick from a state estimate (no rclpy): the planner node and the in-process runner both
call it, so they start, step and stop the gait the same way.

The gait runs while the controller is in WALKING (the node learns it from /controller_status, the
in-process runner from the controller object); it starts on the foot the DCM is nearer to (the other
foot swings first); the feet are measured by the stance-leg kinematics of the estimated state; the
planner replans at ``replan_rate_hz`` of the state's own time.
"""

from __future__ import annotations

import math

import pinocchio as pin

from bruce_common.lipm import DragLipm
from bruce_common.params import ParamValues
from bruce_description import model as desc
from bruce_description.state import RobotStateData

from .core import LEFT, RIGHT, FootstepPlanner, Plan

REPLAN_TOLERANCE_S = 1e-6  # a state this close to the next replan time counts as due (stamp rounding)


class PlannerTick:
    def __init__(self, p: ParamValues, robot: desc.RobotModel | None = None):
        self.p = p
        self.core = FootstepPlanner(p)
        robot = robot or desc.default_model()
        self.model, self.data = robot.pin_model, robot.pin_data()
        self.sole = {LEFT: robot.frame_id(desc.SOLE_FRAMES["l"]), RIGHT: robot.frame_id(desc.SOLE_FRAMES["r"])}
        self.toe_heel = {side: tuple(robot.frame_id(f) for f in desc.CONTACT_FRAMES[s])
                         for side, s in ((LEFT, "l"), (RIGHT, "r"))}
        self._q = pin.neutral(self.model)
        self.period = 1.0 / p.replan_rate_hz
        self.lipm = DragLipm(p.lipm_drag)
        self.last_t = -math.inf
        self.feet(RobotStateData())  # the base quaternion's compiled kernel, loaded now and not at the first tick

    def due(self, t: float) -> bool:
        """A replan is due at this state time (the replan rate, on the robot's time)."""
        return t - self.last_t >= self.period - REPLAN_TOLERANCE_S

    def feet(self, s) -> dict:
        """The feet's pivots {LEFT, RIGHT} (foothold_cop_offset behind the sole centres along each foot's own yaw),
        world frame, from the estimated base pose and joints."""
        q = self._q
        q[0:3] = s.base_pos
        w, x, y, z = s.base_quat_wxyz
        q[3], q[4], q[5], q[6] = x, y, z, w
        q[7:] = s.q
        pin.framesForwardKinematics(self.model, self.data, q)
        off, oMf = self.p.foothold_cop_offset, self.data.oMf
        return {side: desc.sole_pivot(oMf[fid].translation, desc.foot_yaw(oMf[self.toe_heel[side][0]].translation,
                                                                        oMf[self.toe_heel[side][1]].translation), off)
                for side, fid in self.sole.items()}

    def tick(self, s, walking: bool) -> Plan | None:
        """One replan at the state's time ``s.time``; None while the controller is not walking."""
        core = self.core
        if not walking:
            if core.walking:
                core.stop()
            return None
        t = s.time
        feet = self.feet(s)
        heading = s.heading
        # the model's DCM and rate (the LIPM with the stance joints' drag, lipm_drag; the paper's at 0)
        xi, rate = self.lipm.dcm(s.com_pos, s.dcm, s.omega, heading), self.lipm.rate(s.omega)
        if not core.walking:
            # first swing: the foot the DCM is farther from (start on the other one)
            xi_y = float(xi[1])
            stance = LEFT if abs(xi_y - feet[LEFT][1]) < abs(xi_y - feet[RIGHT][1]) else RIGHT
            core.start(t, stance, feet[stance], rate, heading)
        swing = "r" if core.stance == LEFT else "l"
        self.last_t = t
        return core.tick(t, xi, rate, heading, feet, bool(s.contact[swing]))
