"""bruce_wbc node: /robot_state (+ /footstep_plan) -> /joint_commands, /controller_status, /diagnostics.

A thin wrapper around bruce_wbc.controller.Controller (the same tick the in-process runner calls):
one command per RobotState, stamped with the state's stamp (what the sim's lockstep mode waits for).
/controller_status at ``status_rate_hz`` and at every mode change (the planner starts walking on it).
A watchdog on the robot's time (the node clock: /clock with use_sim_time, else the system clock) turns
a silent estimator into FAULT: in lockstep a stalled sim stalls that clock too, so machine load alone
never faults the robot; in real time a stall of this process is not read as a silent estimator (the verdict
waits for the next check, after the states that came meanwhile: bruce_common.timing.StaleWatch).
"""

from __future__ import annotations

import time

from bruce_common import ros_runtime
from bruce_common.params import declare_and_load
from bruce_common.timing import CTRL_CMD, EventTrace, GapMeter, Housekeeping, Rolling, StaleWatch
from bruce_description import model as desc
from bruce_description.state import RobotStateData, stamp_seconds, state_from_msg

from . import modes
from .config import NODE_NAME, WBC_PARAMS
from .controller import Controller

WATCHDOG_RATE_HZ = 50.0
DIAGNOSTICS_RATE_HZ = 1.0
TICKS_KEPT = 2000  # tick times kept for the status percentiles


class WbcNode:
    def __init__(self, state_topic: bool = True, housekeeping: Housekeeping | None = None):
        """``state_topic=False``: the state comes from ``on_state_data`` and the plan from
        ``controller.set_plan`` (the estimator and planner nodes in the same process,
        bruce_bringup.control_container) instead of /robot_state and /footstep_plan. ``housekeeping``: the
        process's scheduler of the periodic reports (default: this node's timers; the watchdog is always one)."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node

        from bruce_msgs.msg import ControllerStatus, FootstepPlan, JointCommand, RobotState
        from bruce_msgs.srv import SetMode
        from bruce_planner.convert import plan_from_msg

        qos = ros_runtime.reliable_qos
        self.node = n = Node(NODE_NAME)
        self.log = n.get_logger()
        self.p = declare_and_load(n, WBC_PARAMS)
        self.controller = Controller(self.p)
        self.pub_cmd = n.create_publisher(JointCommand, "joint_commands", qos())
        self.pub_status = n.create_publisher(ControllerStatus, "controller_status", qos(10))
        self.pub_diag = n.create_publisher(DiagnosticArray, "/diagnostics", qos(10))
        # depth 1: a controller acts on the newest state only; a backlog would only add latency
        if state_topic:
            n.create_subscription(RobotState, "robot_state", self._on_state, qos(1))
            n.create_subscription(FootstepPlan, "footstep_plan", self._on_plan, qos())  # every touchdown flag
        n.create_service(SetMode, "controller/set_mode", self._on_set_mode)
        steady = ros_runtime.steady_clock()
        n.create_timer(1.0 / WATCHDOG_RATE_HZ, self._watchdog, clock=steady)
        hk = housekeeping or Housekeeping(n)
        hk.every(1.0 / self.p.status_rate_hz, self._publish_status)
        hk.every(1.0 / DIAGNOSTICS_RATE_HZ, self._publish_diagnostics)
        self.cmd = JointCommand(name=list(desc.JOINT_NAMES))
        self.ControllerStatus, self.DiagnosticArray = ControllerStatus, DiagnosticArray
        self._plan_from_msg = plan_from_msg
        self.state = RobotStateData()  # filled from /robot_state
        self.last_state = self.state  # the state of the last tick (a watchdog's or the shutdown's damping tick)
        self.last_state_time: float | None = None  # stamp of the last RobotState [s]
        self.state_watch = StaleWatch(self.p.state_timeout_s)  # this process's own stall is not a silent state
        self.last_stamp = None
        self.tick_us = Rolling(TICKS_KEPT)  # the controller tick
        self.tick_stats = (0.0, 0.0)  # its p50 and p99 [us] at the last diagnostics (for /controller_status)
        self.state_gaps = GapMeter()  # the longest wall-clock time between two robot_state messages
        self.cpu_us = Rolling(TICKS_KEPT)
        self.callback_us = Rolling(TICKS_KEPT)  # message in -> command out, conversions included
        self.deadline_us = 1e6 / self.p.control_rate_hz
        self.deadline_misses = 0
        self.commands = 0
        self.trace = EventTrace() if self.p.trace_file else None  # the process's trace (bruce-control shares it)

    # ------------------------------------------------------------------
    def _on_set_mode(self, req, resp):
        resp.success, resp.message = self.controller.request(req.mode)
        return resp

    def _on_plan(self, msg) -> None:
        self.controller.set_plan(self._plan_from_msg(msg), stamp_seconds(msg.header.stamp))

    def _on_state(self, msg) -> None:
        t0 = time.perf_counter()
        self.on_state_data(state_from_msg(msg, self.state), msg.header.stamp, t0)

    def on_state_data(self, s, stamp, t0: float | None = None) -> None:
        """One control tick on a state estimate (bruce_description.state.RobotStateData), stamped ``stamp``."""
        t0 = time.perf_counter() if t0 is None else t0
        self.state_gaps.tick()
        self.last_state_time = s.time
        self.last_stamp = stamp
        self.last_state = s
        mode_before = self.controller.mode
        out = self.controller.tick(s)
        self._publish_command(out.command, stamp)
        self.tick_us.append(out.tick_us)
        self.cpu_us.append(self.controller.cpu_us)
        cb = (time.perf_counter() - t0) * 1e6
        self.callback_us.append(cb)
        if cb > self.deadline_us:
            self.deadline_misses += 1
        if out.mode_changed:
            self.log.info(f"mode {modes.NAMES[mode_before]} -> {modes.NAMES[out.mode]}: {out.reason}")
            self._publish_status()

    def republish(self) -> None:
        """The last command again, unchanged (the robot's time has not moved: a subscriber that matched late, e.g.
        a sim waiting for its first command, still gets it; nothing is recomputed)."""
        if self.last_stamp is not None and self.commands:
            self.pub_cmd.publish(self.cmd)

    def _publish_command(self, cmd, stamp) -> None:
        c = self.cmd
        c.header.stamp = stamp
        c.mode = int(cmd.mode)
        c.position, c.velocity, c.effort = cmd.q_ref.tolist(), cmd.dq_ref.tolist(), cmd.tau_ff.tolist()
        c.kp, c.kd = cmd.kp.tolist(), cmd.kd.tolist()
        self.pub_cmd.publish(c)
        self.commands += 1
        if self.trace is not None:
            self.trace.mark(CTRL_CMD, stamp.sec * 1_000_000_000 + stamp.nanosec)

    def on_shutdown(self) -> None:
        """Ctrl-C / SIGTERM: the last command is damping (before the drivers are stopped), held
        until the subscribers acknowledged it: destroying the writer right away can drop it."""
        if self.last_stamp is not None:
            self.controller.request(modes.DAMPING)
            self._publish_command(self.controller.tick(self.last_state).command, self.last_stamp)
            if not ros_runtime.wait_acked(self.pub_cmd, self.p.shutdown_ack_timeout_s):
                self.log.warning("the damping command was not acknowledged in time")
        if self.trace is not None:
            self.trace.save(self.p.trace_file)

    def _watchdog(self) -> None:
        """No state for state_timeout_s of the robot's time while balancing, at two checks in a row: FAULT, one
        damping command."""
        if self.last_state_time is None or self.controller.mode not in (modes.STANDING, modes.WALKING):
            self.state_watch.reset()
            return
        now = self.node.get_clock().now().nanoseconds * 1e-9
        if self.state_watch.stale(now - self.last_state_time):
            self.controller.fault(f"robot_state stale for {now - self.last_state_time:.3f} s")
            wall = time.monotonic() - self.state_gaps.last  # what tells the stream's silence from a stall
            self.log.warning(f"{self.controller.reason}: FAULT, damping (the last state came {1e3 * wall:.0f} ms ago "
                             f"on the wall clock; the longest wall-clock gap between states since the last "
                             f"diagnostics: {1e3 * self.state_gaps.max:.0f} ms)")
            self._publish_command(self.controller.tick(self.last_state).command, self.last_stamp)
            self._publish_status()

    def _publish_status(self) -> None:
        c = self.controller
        s = self.ControllerStatus(node=NODE_NAME, mode=c.mode, reason=c.reason)
        s.header.stamp = self.node.get_clock().now().to_msg()
        s.tick_time_us, s.tick_time_us_p99 = self.tick_stats  # of the last diagnostics: a sort costs 0.2 ms here
        s.qp_solve_time_us, s.qp_status, s.qp_failures = float(c.qp_us), int(c.qp_status), c.qp_failures
        s.deadline_misses = self.deadline_misses
        self.pub_status.publish(s)

    def _publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        c = self.controller
        d = DiagnosticStatus(name=f"{NODE_NAME}: controller", hardware_id="wbc")
        d.level = (DiagnosticStatus.OK if c.mode in (modes.IDLE, modes.STANDING, modes.WALKING)
                   else DiagnosticStatus.ERROR)
        d.message = f"{modes.NAMES[c.mode]}: {c.reason}"
        vals = {"mode": modes.NAMES[c.mode], "commands": str(self.commands), "qp_failures": str(c.qp_failures),
                "rejected_states": str(c.rejected_states), "rejected_plans": str(c.rejected_plans),
                "deadline_misses": str(self.deadline_misses), "deadline_us": f"{self.deadline_us:.0f}",
                "state_gap_ms_max": f"{1e3 * self.state_gaps.take():.1f}"}  # robot_state received, since the last one
        for key, rolling in (("tick_us", self.tick_us), ("cpu_us", self.cpu_us), ("callback_us", self.callback_us)):
            if len(rolling):
                p50, p99 = rolling.percentiles(50, 99)
                vals[f"{key}_p50"], vals[f"{key}_p99"] = f"{p50:.1f}", f"{p99:.1f}"
                if rolling is self.tick_us:
                    self.tick_stats = (p50, p99)
        d.values = [KeyValue(key=k, value=v) for k, v in vals.items()]
        arr = self.DiagnosticArray(status=[d])
        arr.header.stamp = ros_runtime.wall_stamp()  # diagnostics report the machine: the wall clock
        self.pub_diag.publish(arr)


def main(argv=None) -> int:
    return ros_runtime.node_main(WbcNode, NODE_NAME, argv, WBC_PARAMS)


if __name__ == "__main__":
    raise SystemExit(main())
