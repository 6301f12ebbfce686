"""bruce_planner node: /robot_state + /cmd_vel -> /footstep_plan (replan_rate_hz and on touchdown).

The robot walks only while the controller reports MODE_WALKING on
/controller_status (the WBC's status; the SetMode service `planner/set_mode`
does the same for stand-alone use), so a stray /cmd_vel cannot make a
standing robot walk. A stale or invalid RobotState means no new plan, and
the planner's own ControllerStatus says why.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from bruce_description import model as desc
from bruce_description import ros_runtime
from bruce_description.params import declare_and_load
from bruce_description.rosenv import from_ros_time, to_ros_time

from .config import NODE_NAME, PLANNER_PARAMS
from .core import LEFT, RIGHT, FootstepPlanner

MODE_STANDING, MODE_WALKING = 1, 2  # ControllerStatus / SetMode codes


class PlannerNode:
    def __init__(self):
        from geometry_msgs.msg import Twist
        from rclpy.node import Node

        from bruce_description.ros_runtime import reliable_qos as _qos
        from bruce_msgs.msg import ControllerStatus, FootstepPlan, RobotState
        from bruce_msgs.srv import SetMode

        self.node = Node(NODE_NAME)
        self.log = self.node.get_logger()
        self.p = declare_and_load(self.node, PLANNER_PARAMS)
        self.core = FootstepPlanner(self.p)
        robot = desc.default_model()
        self.model, self.data = robot.pin_model, robot.pin_data()
        self.sole = {LEFT: robot.frame_id(desc.SOLE_FRAMES["l"]), RIGHT: robot.frame_id(desc.SOLE_FRAMES["r"])}
        self.q = pin.neutral(self.model)
        self.state = None
        self.walk_requested = False
        self.reason = "waiting for robot_state"
        n = self.node
        self.pub_plan = n.create_publisher(FootstepPlan, "footstep_plan", _qos())
        self.pub_status = n.create_publisher(ControllerStatus, "planner/status", _qos(10))
        n.create_subscription(RobotState, "robot_state", self._on_state, _qos(1))  # the newest state only
        n.create_subscription(Twist, "cmd_vel", self._on_cmd, _qos(10))
        n.create_subscription(ControllerStatus, "controller_status", self._on_controller, _qos(10))
        n.create_service(SetMode, "planner/set_mode", self._on_set_mode)
        n.create_timer(1.0 / self.p["replan_rate_hz"], self._tick)
        n.create_timer(0.1, self._publish_status)
        self.FootstepPlan = FootstepPlan
        self.ControllerStatus = ControllerStatus

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _on_state(self, msg) -> None:
        self.state = msg

    def _on_cmd(self, msg) -> None:
        ok = self.core.cmd.set((msg.linear.x, msg.linear.y, msg.angular.z), self.now())
        if not ok:
            self.log.warning("rejected /cmd_vel with NaN/inf", throttle_duration_sec=1.0)
        elif self.core.cmd.clamped:
            self.log.warning("/cmd_vel clamped to the speed limits", throttle_duration_sec=2.0)

    def _on_controller(self, msg) -> None:
        self.walk_requested = msg.mode == MODE_WALKING

    def _on_set_mode(self, req, resp):
        if req.mode not in (MODE_STANDING, MODE_WALKING):
            resp.success, resp.message = False, "the planner takes STANDING or WALKING"
            return resp
        self.walk_requested = req.mode == MODE_WALKING
        resp.success, resp.message = True, "walking" if self.walk_requested else "standing"
        return resp

    def _feet(self, st) -> dict:
        o = st.base_pose.orientation
        self.q[0:3] = (st.base_pose.position.x, st.base_pose.position.y, st.base_pose.position.z)
        self.q[3:7] = (o.x, o.y, o.z, o.w)
        self.q[7:] = st.q
        pin.framesForwardKinematics(self.model, self.data, self.q)
        return {side: self.data.oMf[fid].translation.copy() for side, fid in self.sole.items()}

    def _tick(self) -> None:
        st = self.state
        now = self.now()
        if st is None:
            return
        age = now - from_ros_time(st.header.stamp)
        if not st.valid or age > self.p["state_timeout_s"]:
            self.reason = f"robot_state {'invalid: ' + st.reason if not st.valid else f'stale ({age:.3f} s)'}"
            return
        core = self.core
        if not self.walk_requested:
            if core.walking:
                core.stop()
            self.reason = "standing (controller not in WALKING)"
            return
        feet = self._feet(st)
        o = st.base_pose.orientation
        heading = math.atan2(2 * (o.w * o.z + o.x * o.y), 1 - 2 * (o.y * o.y + o.z * o.z))
        xi = np.array([st.dcm.x, st.dcm.y])
        if not core.walking:
            # first swing: the foot the DCM is farther from (start on the other one)
            stance = LEFT if abs(xi[1] - feet[LEFT][1]) < abs(xi[1] - feet[RIGHT][1]) else RIGHT
            core.start(now, stance, feet[stance], st.omega, heading)
        swing = RIGHT if core.stance == LEFT else LEFT
        swing_contact = st.right_contact if swing == RIGHT else st.left_contact
        plan = core.tick(now, xi, st.omega, heading, feet, swing_contact)
        self.reason = plan.reason or "walking"
        self._publish_plan(plan)

    def _publish_plan(self, plan) -> None:
        from geometry_msgs.msg import Point, Vector3

        m = self.FootstepPlan()
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.header.frame_id = "odom"
        m.valid = bool(plan.valid and not plan.reason)
        m.stance_side = m.STANCE_LEFT if plan.stance == LEFT else m.STANCE_RIGHT
        m.phase_start = to_ros_time(plan.phase_start)
        m.elapsed, m.step_duration, m.nominal_duration = plan.elapsed, plan.duration, plan.nominal_duration
        m.stance_foot = Point(x=float(plan.stance_foot[0]), y=float(plan.stance_foot[1]), z=float(plan.stance_foot[2]))
        m.footholds = [Point(x=float(f[0]), y=float(f[1]), z=float(f[2])) for f in plan.footholds]
        m.dcm_offsets = [Vector3(x=float(b[0]), y=float(b[1]), z=0.0) for b in plan.offsets]
        m.omega = float(plan.omega)
        m.step_count = int(plan.step_count)
        m.touchdown = bool(plan.touchdown)
        vx, vy, wz = (float(v) for v in self.core.cmd.active)
        m.command.linear.x, m.command.linear.y, m.command.angular.z = vx, vy, wz
        self.pub_plan.publish(m)

    def _publish_status(self) -> None:
        s = self.ControllerStatus(node=NODE_NAME)
        s.header.stamp = self.node.get_clock().now().to_msg()
        s.mode = MODE_WALKING if self.core.walking else MODE_STANDING
        s.qp_solve_time_us = float(self.core.last_qp_us)
        s.qp_failures = int(self.core.qp_failures)
        s.qp_status = 1
        s.reason = self.reason
        self.pub_status.publish(s)


def main(argv=None) -> int:
    return ros_runtime.node_main(PlannerNode, NODE_NAME, argv)


if __name__ == "__main__":
    raise SystemExit(main())
