"""bruce_planner node: /robot_state + /cmd_vel -> /footstep_plan (replan_rate_hz of the robot's time).

A thin wrapper around bruce_planner.tick.PlannerTick (the same tick the in-process runner calls). It
plans on the RobotState messages themselves (no timer on simulated time): a state whose stamp is a
replan period after the last plan's is planned from, and the plan carries that state's stamp. The
robot walks only while the controller reports MODE_WALKING on /controller_status (the WBC's status;
the SetMode service `planner/set_mode` does the same for stand-alone use), so a stray /cmd_vel cannot
make a standing robot walk. An invalid RobotState means no new plan; the planner's own status says why.
"""

from __future__ import annotations

from bruce_common import ros_runtime
from bruce_common.params import declare_and_load
from bruce_common.timing import Housekeeping, RateGate
from bruce_description.state import RobotStateData, state_from_msg, well_formed

from .config import NODE_NAME, PLANNER_PARAMS
from .convert import plan_to_msg
from .tick import PlannerTick

STATUS_RATE_HZ = 10.0
DIAGNOSTICS_RATE_HZ = 1.0


class PlannerNode:
    def __init__(self, state_topic: bool = True, housekeeping: Housekeeping | None = None):
        """``state_topic=False``: the state and the controller's mode come from ``plan_on``, called by the
        estimator node in the same process (bruce_bringup.control_container), instead of /robot_state and
        /controller_status. ``housekeeping``: the process's scheduler of the periodic reports (default: this
        node's timers)."""
        from geometry_msgs.msg import Point, Twist, Vector3
        from rclpy.node import Node

        from bruce_common.ros_runtime import reliable_qos as _qos
        from bruce_msgs.msg import ControllerStatus, FootstepPlan, RobotState
        from bruce_msgs.srv import SetMode

        self.node = n = Node(NODE_NAME)
        self.log = n.get_logger()
        self.p = declare_and_load(n, PLANNER_PARAMS)
        self.tick = PlannerTick(self.p)
        self.core = self.tick.core
        self.state = RobotStateData()
        well_formed(self.state)  # the state check's kernel, loaded now, not at the first state
        self.rejected_states = 0  # robot_state marked valid with NaN/inf or the wrong sizes
        self.last_state_time: float | None = None
        self.walk_requested = False
        self.reason = "waiting for robot_state"
        self.pub_plan = n.create_publisher(FootstepPlan, "footstep_plan", _qos())
        self.pub_status = n.create_publisher(ControllerStatus, "planner/status", _qos(10))
        if state_topic:
            n.create_subscription(RobotState, "robot_state", self._on_state, _qos(1))  # the newest state only
            n.create_subscription(ControllerStatus, "controller_status", self._on_controller, _qos(10))
        n.create_subscription(Twist, "cmd_vel", self._on_cmd, _qos(10))
        n.create_service(SetMode, "planner/set_mode", self._on_set_mode)
        hk = housekeeping or Housekeeping(n)
        hk.every(1.0 / STATUS_RATE_HZ, self._publish_status)
        hk.every(1.0 / DIAGNOSTICS_RATE_HZ, self._publish_diagnostics)
        from diagnostic_msgs.msg import DiagnosticArray

        self.pub_diag = n.create_publisher(DiagnosticArray, "/diagnostics", _qos(10))
        self.DiagnosticArray = DiagnosticArray
        self.plans = 0
        self.FootstepPlan, self.ControllerStatus = FootstepPlan, ControllerStatus
        self.Point, self.Vector3 = Point, Vector3
        self.msg = FootstepPlan()
        self.msg.header.frame_id = "odom"
        self.publish_gate = None if state_topic else RateGate(self.p.composed_plan_rate_hz)

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _on_state(self, msg) -> None:
        if not self.tick.due(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9):
            return  # between replans: nothing to convert
        plan = self.plan_on(state_from_msg(msg, self.state), self.walk_requested)
        if plan is not None:
            self.publish(plan, msg.header.stamp)

    def plan_on(self, s, walking: bool):
        """One replan on a state estimate (RobotStateData) if one is due; the plan or None."""
        if not self.tick.due(s.time):
            return None
        self.last_state_time = s.time
        if not s.valid:
            self.reason = f"robot_state invalid: {s.reason}"
            return None
        if not well_formed(s):
            self.rejected_states += 1
            self.reason = "robot_state invalid: marked valid, with NaN/inf or the wrong sizes"
            return None
        plan = self.tick.tick(s, walking)
        if plan is None:
            self.reason = "standing (controller not in WALKING)"
            return None
        self.reason = plan.reason or "walking"
        return plan

    def publish(self, plan, stamp) -> None:
        """/footstep_plan, stamped with the state the plan was computed from (composed: at composed_plan_rate_hz
        and at every touchdown)."""
        if self.publish_gate is not None and not self.publish_gate.due(plan.phase_start + plan.elapsed) \
                and not plan.touchdown:
            return
        m = self.msg
        plan_to_msg(plan, m, self.Point, self.Vector3)
        m.header.stamp = stamp
        self.pub_plan.publish(m)

    def _on_cmd(self, msg) -> None:
        f = self.core.cmd
        clamped = f.clamped
        ok = f.set((msg.linear.x, msg.linear.y, msg.angular.z), self.now())
        if not ok:
            self.log.warning("rejected /cmd_vel with NaN/inf", throttle_duration_sec=1.0)
        elif f.clamped != clamped:
            self.log.warning(f"/cmd_vel ({msg.linear.x:.3g}, {msg.linear.y:.3g}, {msg.angular.z:.3g}) clamped to "
                             f"the speed limits ({', '.join(f'{v:.3g}' for v in f.target)})",
                             throttle_duration_sec=2.0)

    def _publish_diagnostics(self) -> None:
        """/diagnostics on the wall clock: the gait's state, the command filter's rejections and clamps."""
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        core, f = self.core, self.core.cmd
        d = DiagnosticStatus(name=f"{NODE_NAME}: planner", hardware_id="planner")
        stale = self.reason.startswith("robot_state stale") or self.reason.startswith("robot_state invalid")
        d.level = (DiagnosticStatus.ERROR if core.fault or stale else
                   DiagnosticStatus.WARN if f.rejected or f.clamped else DiagnosticStatus.OK)
        d.message = self.reason
        vals = {"walking": str(core.walking), "steps": str(getattr(core, "step_count", 0)),
                "cmd_vel_rejected": str(f.rejected), "cmd_vel_clamped": str(f.clamped),
                "cmd_target": ", ".join(f"{v:.3f}" for v in f.target),
                "cmd_active": ", ".join(f"{v:.3f}" for v in f.active),
                "qp_failures": str(core.qp_failures), "qp_solve_us": f"{core.last_qp_us:.1f}",
                "rejected_states": str(self.rejected_states),
                "fault": core.fault or "none"}
        d.values = [KeyValue(key=k, value=v) for k, v in vals.items()]
        arr = self.DiagnosticArray(status=[d])
        arr.header.stamp = ros_runtime.wall_stamp()
        self.pub_diag.publish(arr)

    def _on_controller(self, msg) -> None:
        self.walk_requested = msg.mode == msg.MODE_WALKING

    def _on_set_mode(self, req, resp):
        if req.mode not in (self.ControllerStatus.MODE_STANDING, self.ControllerStatus.MODE_WALKING):
            resp.success, resp.message = False, "the planner takes STANDING or WALKING"
            return resp
        self.walk_requested = req.mode == self.ControllerStatus.MODE_WALKING
        resp.success, resp.message = True, "walking" if self.walk_requested else "standing"
        return resp

    def _publish_status(self) -> None:
        if self.last_state_time is not None:
            age = self.now() - self.last_state_time
            if age > self.p.state_timeout_s:
                self.reason = f"robot_state stale ({age:.3f} s)"
        cs = self.ControllerStatus
        s = cs(node=NODE_NAME)
        s.header.stamp = self.node.get_clock().now().to_msg()
        s.mode = cs.MODE_WALKING if self.core.walking else cs.MODE_STANDING
        s.qp_solve_time_us = float(self.core.last_qp_us)
        s.qp_failures = int(self.core.qp_failures)
        s.qp_status = 1
        s.reason = self.reason
        self.pub_status.publish(s)


def main(argv=None) -> int:
    return ros_runtime.node_main(PlannerNode, NODE_NAME, argv, PLANNER_PARAMS)


if __name__ == "__main__":
    raise SystemExit(main())
