"""bruce_wbc node: /robot_state (+ /footstep_plan) -> /joint_commands, /controller_status.

One control tick per RobotState sample; the command is stamped with the
state's stamp (what the sim's lockstep mode waits for). Modes follow
bruce_wbc.modes: IDLE holds the stand posture with joint PD (the robot on its
stand), STANDING balances with the whole-body QP, DAMPING/FALLEN/FAULT
command damping. A wall-clock watchdog turns a silent estimator into FAULT.
WALKING follows /footstep_plan: stance and swing from the plan, the swing
ankle on a regenerated trajectory to the planned foothold, and the swing leg's
joint PD around its IK solution (eq. 15).
"""

from __future__ import annotations

import math
import time

import numpy as np

from bruce_description import model as desc
from bruce_description import ros_runtime
from bruce_description.joint_command import MODE_DAMPING, MODE_DIRECT_FORCE
from bruce_description.params import declare_and_load
from bruce_description.rosenv import from_ros_time

from . import modes
from .config import NODE_NAME, WBC_PARAMS
from .core import WbcReference, WholeBodyController
from .ik import LegIK
from .walking import WalkingReference

IDLE_HOLD_KP, IDLE_HOLD_KD = 60.0, 1.0  # the BEAR position-mode start-up gains
STATUS_RATE_HZ = 20.0


class WbcNode:
    def __init__(self):
        from rclpy.clock import Clock, ClockType
        from rclpy.node import Node

        from bruce_msgs.msg import ControllerStatus, FootstepPlan, JointCommand, RobotState
        from bruce_msgs.srv import SetMode

        qos = ros_runtime.reliable_qos
        self.node = Node(NODE_NAME)
        self.log = self.node.get_logger()
        self.p = declare_and_load(self.node, WBC_PARAMS)
        self.core = WholeBodyController(self.p)
        self.machine = modes.ModeMachine(self.p)
        self.stand = desc.default_model().stand_joint_positions
        n = self.node
        self.pub_cmd = n.create_publisher(JointCommand, "joint_commands", qos())
        self.pub_status = n.create_publisher(ControllerStatus, "controller_status", qos(10))
        # depth 1: a controller acts on the newest state only; a backlog would only add latency
        n.create_subscription(RobotState, "robot_state", self._on_state, qos(1))
        n.create_subscription(FootstepPlan, "footstep_plan", self._on_plan, qos())  # every touchdown flag
        n.create_service(SetMode, "controller/set_mode", self._on_set_mode)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        n.create_timer(1.0 / STATUS_RATE_HZ, self._publish_status, clock=steady)
        n.create_timer(0.02, self._watchdog, clock=steady)
        self.cmd = JointCommand(name=list(desc.JOINT_NAMES))
        self.ControllerStatus = ControllerStatus
        self.ref: WbcReference | None = None
        self.last_tau = np.zeros(desc.N_JOINTS)
        self.last_state_wall: float | None = None
        self.tick_us: list[float] = []
        self.qp_us = 0.0
        self.qp_status = 0
        self.qp_failures = 0
        self.deadline_misses = 0
        self.last_stamp = None
        self.plan = None
        self.plan_time = -math.inf  # sim time of the latest plan
        self.walk_start = -math.inf
        self.touchdown_seen = False
        self.swing_cmd = None  # (side, q_leg, dq_leg) of the swing leg's IK compensation
        self.walking_ref = WalkingReference(self.p, self.core.sole_to_ankle)
        self.ik = LegIK(self.core.model, self.core.ankle_ids, self.core.robot_foot_offset)
        sim_time = self.node.get_parameter("use_sim_time").value
        self.wall_timeout = self.p["sim_time_wall_timeout_s"] if sim_time else self.p["state_timeout_s"]

    # ------------------------------------------------------------------
    def _on_set_mode(self, req, resp):
        resp.success, resp.message = self.machine.request(req.mode)
        return resp

    def _on_plan(self, msg) -> None:
        if not msg.valid:
            return
        self.plan = _Plan(msg)
        self.plan_time = from_ros_time(msg.header.stamp)
        self.touchdown_seen = self.touchdown_seen or msg.touchdown

    def _on_state(self, msg) -> None:
        t0 = time.perf_counter()
        self.last_state_wall = time.monotonic()
        self.last_stamp = msg.header.stamp
        o = msg.base_pose.orientation
        rot = desc.quat_to_matrix_wxyz(np.array([o.w, o.x, o.y, o.z]))
        tilt = math.acos(max(-1.0, min(1.0, rot[2, 2])))
        qp_ok = True
        mode_before = self.machine.mode
        if self.p["auto_stand"] and mode_before == modes.IDLE and msg.valid:
            self.machine.request(modes.STANDING)
        if msg.valid and mode_before in (modes.STANDING, modes.WALKING):
            p = msg.base_pose.position
            lv, av = msg.base_twist.linear, msg.base_twist.angular
            self.core.set_state(np.array([p.x, p.y, p.z]), rot, np.array([lv.x, lv.y, lv.z]),
                                np.array([av.x, av.y, av.z]), np.asarray(msg.q), np.asarray(msg.dq))
            if self.ref is None:
                self.ref = self._standing_reference(rot)
            ref = self.ref
            self.swing_cmd = None
            t_now = from_ros_time(msg.header.stamp)
            if mode_before == modes.WALKING and self.plan is not None and self.plan_time >= self.walk_start:
                ref = self._walking_reference(t_now, rot)
            out = self.core.solve(ref)
            self.qp_us, self.qp_status = out.solve_time_us, out.status
            qp_ok = out.status == 1
            if qp_ok:
                self.last_tau = out.tau
            else:
                self.qp_failures += 1
        com_speed = math.hypot(msg.com_velocity.x, msg.com_velocity.y)
        t_now = from_ros_time(msg.header.stamp)
        plan_age = t_now - max(self.plan_time, self.walk_start)  # grace for the first plan after WALKING
        mode = self.machine.step(modes.Inputs(
            time=t_now, state_valid=msg.valid, state_age=0.0, tilt=tilt,
            any_contact=msg.left_contact or msg.right_contact, com_speed=com_speed, plan_age=plan_age,
            qp_ok=qp_ok, touchdown=self.touchdown_seen))
        self.touchdown_seen = False
        if mode != mode_before:
            self.log.info(f"mode {modes.NAMES[mode_before]} -> {modes.NAMES[mode]}: {self.machine.reason}")
            if mode == modes.STANDING:
                self.ref = None  # a new standing reference from the next state
            if mode == modes.WALKING:
                self.walk_start = t_now
                self.plan = None
                self.walking_ref.reset()
        self._command(mode, np.asarray(msg.q))
        tick_us = (time.perf_counter() - t0) * 1e6
        self.tick_us.append(tick_us)
        if tick_us > self.p["tick_deadline_us"]:
            self.deadline_misses += 1
        if len(self.tick_us) > 5000:
            del self.tick_us[:2500]

    def _standing_reference(self, rot) -> WbcReference:
        core = self.core
        feet = np.mean([core.data.oMf[f].translation for f in core.contact_ids], axis=0)
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        c, s = math.cos(yaw), math.sin(yaw)
        level = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return WbcReference(np.array([feet[0], feet[1], feet[2] + self.p["stand_com_height"]]), np.zeros(3), level,
                            {"l": True, "r": True})

    def _walking_reference(self, t: float, rot) -> WbcReference:
        core = self.core
        heading = math.atan2(rot[1, 0], rot[0, 0])
        ankles = {side: core.data.oMf[core.ankle_ids[side]].translation.copy() for side in "lr"}
        cmd = self.plan.command
        c, s = math.cos(heading), math.sin(heading)
        v_cmd = np.array([c * cmd[0] - s * cmd[1], s * cmd[0] + c * cmd[1]])
        ref = self.walking_ref.reference(t, self.plan, ankles, heading, v_cmd, cmd[2], core.com)
        for side, (p_ref, v_ref, _a) in ref.swing_pos.items():  # IK compensation (15)
            q_leg, dq_leg = self.ik.solve(core.q, core.v, side, p_ref, v_ref, ref.swing_yaw.get(side, heading))
            self.swing_cmd = (side, q_leg, dq_leg)
        return ref

    def _command(self, mode: int, q: np.ndarray) -> None:
        c, n = self.cmd, desc.N_JOINTS
        c.header.stamp = self.last_stamp
        if mode == modes.IDLE:
            c.mode = MODE_DIRECT_FORCE
            c.position, c.velocity, c.effort = self.stand.tolist(), [0.0] * n, [0.0] * n
            c.kp, c.kd = [IDLE_HOLD_KP] * n, [IDLE_HOLD_KD] * n
        elif mode in (modes.STANDING, modes.WALKING):
            c.mode = MODE_DIRECT_FORCE
            c.position, c.velocity = q.tolist(), [0.0] * n
            c.effort = np.clip(self.last_tau, -desc.TORQUE_LIMIT, desc.TORQUE_LIMIT).tolist()
            kp, kd = np.full(n, self.p["joint_kp"]), np.full(n, self.p["joint_kd"])
            if mode == modes.WALKING and self.swing_cmd is not None:
                side, q_leg, dq_leg = self.swing_cmd
                leg = slice(0, 5) if side == "r" else slice(5, 10)
                q_ref, dq_ref = q.copy(), np.zeros(n)
                q_ref[leg], dq_ref[leg] = q_leg, dq_leg
                kp[leg], kd[leg] = self.p["swing_joint_kp"], self.p["swing_joint_kd"]
                c.position, c.velocity = q_ref.tolist(), dq_ref.tolist()
            c.kp, c.kd = kp.tolist(), kd.tolist()
        else:
            c.mode = MODE_DAMPING
            c.position = c.velocity = c.effort = [0.0] * n
            c.kp, c.kd = [0.0] * n, [self.p["damping_kd"]] * n
        self.pub_cmd.publish(c)

    def on_shutdown(self) -> None:
        """Ctrl-C / SIGTERM: the last command is damping (before the drivers are stopped), held
        until the subscribers acknowledged it: destroying the writer right away can drop it."""
        if self.last_stamp is not None:
            self._command(modes.DAMPING, np.zeros(desc.N_JOINTS))
            if not ros_runtime.wait_acked(self.pub_cmd, self.p["shutdown_ack_timeout_s"]):
                self.log.warning("the damping command was not acknowledged in time")

    def _watchdog(self) -> None:
        if self.last_state_wall is None:
            return
        if time.monotonic() - self.last_state_wall > self.wall_timeout and \
                self.machine.mode in (modes.STANDING, modes.WALKING):
            self.machine.fault("robot_state stale")
            self.log.warning("robot_state stale: FAULT, damping")
            self._command(modes.FAULT, np.zeros(desc.N_JOINTS))

    def _publish_status(self) -> None:
        s = self.ControllerStatus(node=NODE_NAME, mode=self.machine.mode, reason=self.machine.reason)
        s.header.stamp = self.node.get_clock().now().to_msg()
        s.tick_time_us = float(np.median(self.tick_us[-200:])) if self.tick_us else 0.0
        s.tick_time_us_p99 = float(np.percentile(self.tick_us[-1000:], 99)) if self.tick_us else 0.0
        s.qp_solve_time_us, s.qp_status, s.qp_failures = float(self.qp_us), int(self.qp_status), self.qp_failures
        s.deadline_misses = self.deadline_misses
        self.pub_status.publish(s)


class _Plan:
    """The fields of a FootstepPlan the walking reference uses."""

    def __init__(self, msg):
        self.stance = int(msg.stance_side)
        self.phase_start = from_ros_time(msg.phase_start)
        self.duration = float(msg.step_duration)
        self.footholds = [(f.x, f.y, f.z) for f in msg.footholds]
        self.stance_foot = (msg.stance_foot.x, msg.stance_foot.y, msg.stance_foot.z)
        self.command = (msg.command.linear.x, msg.command.linear.y, msg.command.angular.z)
        self.omega = float(msg.omega)


def main(argv=None) -> int:
    return ros_runtime.node_main(WbcNode, NODE_NAME, argv)


if __name__ == "__main__":
    raise SystemExit(main())
