"""bruce_sim node: the MuJoCo robot behind the hardware driver's topics.

Publishes  /clock (clock_rate_hz), /joint_states, /imu, /foot_contacts (control_rate_hz),
           /sim/ground_truth (Odometry), /sim/com (PointStamped) (ground_truth_rate_hz), /diagnostics
Subscribes /joint_commands (bruce_msgs/JointCommand)
Services   /sim/apply_push (bruce_msgs/ApplyPush), /sim/reset (std_srvs/Trigger),
           /sim/step (bruce_msgs/StepSim: pause, resume, step)

One tick = one control period: physics steps with the latest command, then the sensors of the new
time are published. The physics runs inside the node's executor (callbacks on the main thread), never
on a thread beside it:
  realtime  a steady-clock timer at the control rate drives the ticks; a command stamped with tick k's
            time that has not arrived when tick k+1's physics starts is a late command (counted: on the
            robot, the actuators would hold the previous one for that period)
  lockstep  the command stamped >= t_k, as it arrives, advances the sim to tick k+1 (or, after
            lockstep_timeout_s of wall time without it, a steady timer does, counted). Results then do
            not depend on machine load.
The sensor-to-command latency is measured on the wall clock: from publishing tick k's sensors to the
arrival of the command stamped t_k. Diagnostics are paced by the wall clock (they report the machine).
"""

from __future__ import annotations

import math
import sys
import time

from bruce_common import cdr, ros_runtime
from bruce_common.params import ParameterError, declare_and_load
from bruce_common.ros_runtime import reliable_qos
from bruce_common.rosenv import to_ros_time
from bruce_common.timing import SIM_CMD, SIM_PUB, SIM_TICK, EventTrace, Housekeeping, LatencyHistogram
from bruce_description import model as desc
from bruce_description.joint_command import CommandRejected, parse_command

from .config import NODE_NAME, SIM_PARAMS
from .physics import SimPhysics

STAMP_TOLERANCE_S = 1e-6  # stamps within this of a tick time are that tick (nanosecond rounding)
PUBLISH_TIMES_KEPT = 64  # ticks whose wall publish time is kept for the latency measurement
CATCH_UP_LIMIT_S = 0.1  # realtime: behind the wall clock by more than this, the sim stops trying to catch up


class SimNode:
    """Owns an rclpy node and a SimPhysics; the executor's callbacks run the ticks."""

    def __init__(self, args=None):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState
        from std_srvs.srv import Trigger

        from bruce_msgs.msg import FootContacts, JointCommand
        from bruce_msgs.srv import ApplyPush, StepSim

        self.node = Node(NODE_NAME, cli_args=args)
        self.log = self.node.get_logger()
        self.p = p = declare_and_load(self.node, SIM_PARAMS)
        self.sim = SimPhysics(p)
        self.lockstep = p.time_mode == "lockstep"
        self.period = self.sim.control_period
        self.latest_cmd_stamp = -math.inf
        self.latency = LatencyHistogram()  # wall time, tick k's sensors published -> its command, whole run
        self.trace = EventTrace() if p.trace_file else None
        if self.trace is not None:
            self.trace.watch_gc()
        self.published_at: dict[int, float] = {}  # tick stamp [ns] -> wall time of its publication
        self.stats = {"lockstep_timeouts": 0, "rejected_commands": 0, "accepted_commands": 0,
                      "future_commands": 0, "late_commands": 0, "ticks": 0, "rtf": 0.0}
        self.paused = p.start_paused
        self.pending_steps = 0
        self.waiting_for_first_command = p.wait_for_first_command
        self.next_held_publish = -math.inf  # perf_counter: the next republication of held sensors
        self.clock_every = max(1, round(1.0 / (p.clock_rate_hz * self.period)))
        self.gt_every = max(1, round(1.0 / (p.ground_truth_rate_hz * self.period)))
        self._rtf_ref = (time.perf_counter(), self.sim.time)
        self.stop_event = None  # set by main(): SIGINT/SIGTERM and the viewer's window end the node

        n = self.node
        self.pub_clock = n.create_publisher(Clock, "/clock", reliable_qos(10))
        self.pub_js = n.create_publisher(JointState, "joint_states", reliable_qos())
        self.pub_imu = n.create_publisher(Imu, "imu", reliable_qos())
        self.pub_contacts = n.create_publisher(FootContacts, "foot_contacts", reliable_qos())
        self.pub_gt = n.create_publisher(Odometry, "sim/ground_truth", reliable_qos())
        self.pub_com = n.create_publisher(PointStamped, "sim/com", reliable_qos())
        self.pub_diag = n.create_publisher(DiagnosticArray, "/diagnostics", reliable_qos(10))
        # raw: the command's fields are read from its CDR bytes (bruce_common.cdr); a rejected command costs
        # no conversion into a Python message (a flood of bad ones must not starve the good ones)
        n.create_subscription(JointCommand, "joint_commands", self._on_command_raw, reliable_qos(), raw=True)
        self._cmd_reader = cdr.NamedArrays(5, with_u8=True)
        self._JointCommand = JointCommand
        n.create_service(ApplyPush, "sim/apply_push", self._on_push)
        n.create_service(Trigger, "sim/reset", self._on_reset)
        n.create_service(StepSim, "sim/step", self._on_step)
        steady = ros_runtime.steady_clock()
        self.wall_period = self.period / p.real_time_factor
        # lockstep: a timeout timer advances a tick whose command does not come; the ticks themselves are
        # run by run() (realtime: at absolute deadlines; lockstep: by the command callback)
        self.timeout_timer = (n.create_timer(p.lockstep_timeout_s, self._on_lockstep_timeout, clock=steady)
                              if self.lockstep else None)
        # the reports run in the slack of the control period: after a tick's command is in (one per tick), or
        # by a slow backstop timer while no commands come
        self.housekeeping = Housekeeping()
        self.next_tick_wall = math.inf  # realtime: the next tick's wall deadline (perf_counter), for the reports
        self.housekeeping.every(1.0 / p.diagnostics_rate_hz, self.publish_diagnostics)
        self.housekeeping.trace = self.trace
        self.housekeeping.start_backstop(n)  # no commands (waiting, paused, a stalled controller): reports go out

        # Pre-allocated messages, filled in place every tick.
        self.msg_clock = Clock()
        self.msg_js = JointState(name=list(desc.JOINT_NAMES))
        self.msg_imu = Imu()
        self.msg_imu.header.frame_id = "imu_link"
        self.msg_imu.orientation_covariance[0] = -1.0  # no orientation: gyro + accelerometer only
        if p.sensor_noise:
            g, a = p.gyro_noise_std ** 2, p.accel_noise_std ** 2
            self.msg_imu.angular_velocity_covariance = [g, 0.0, 0.0, 0.0, g, 0.0, 0.0, 0.0, g]
            self.msg_imu.linear_acceleration_covariance = [a, 0.0, 0.0, 0.0, a, 0.0, 0.0, 0.0, a]
        self.msg_contacts = FootContacts()
        self.msg_gt = Odometry()
        self.msg_gt.header.frame_id = "world"
        self.msg_gt.child_frame_id = "base_link"
        self.msg_com = PointStamped()
        self.msg_com.header.frame_id = "world"
        self._rclpy = rclpy
        self.viewer = self._open_viewer() if p.viewer else None
        self.log.info(
            f"bruce_sim up: terrain={p.terrain} mode={p.time_mode} "
            f"rate={p.control_rate_hz:.0f} Hz dt={p.physics_dt} substeps={self.sim.substeps}")
        self.publish_tick()

    # commands -------------------------------------------------------------
    def _on_command_raw(self, data: bytes) -> None:
        try:
            sec, nsec, mode, names, arrays = self._cmd_reader.read(data)
        except cdr.CdrError:
            from rclpy.serialization import deserialize_message

            m = deserialize_message(data, self._JointCommand)
            sec, nsec, mode, names = m.header.stamp.sec, m.header.stamp.nanosec, m.mode, m.name
            arrays = [m.position, m.velocity, m.effort, m.kp, m.kd]
        self._command(sec, nsec, mode, names, arrays)

    def _on_command(self, msg) -> None:
        self._command(msg.header.stamp.sec, msg.header.stamp.nanosec, msg.mode, msg.name,
                      [msg.position, msg.velocity, msg.effort, msg.kp, msg.kd])

    def _command(self, sec: int, nsec: int, mode: int, names, arrays) -> None:
        stamp = sec + nsec * 1e-9
        if stamp > self.sim.time + STAMP_TOLERANCE_S:  # from the future: would release lockstep for good
            self.stats["future_commands"] += 1
            self.stats["rejected_commands"] += 1
            self.log.warning(f"rejected /joint_commands stamped {stamp:.4f} s, ahead of the sim clock "
                             f"{self.sim.time:.4f} s", throttle_duration_sec=1.0)
            return
        try:
            cmd = parse_command(mode, names, *arrays, stamp, self.p.kp_max, self.p.kd_max)
        except CommandRejected as exc:
            self.stats["rejected_commands"] += 1
            self.log.warning(f"rejected /joint_commands: {exc}", throttle_duration_sec=1.0)
            return
        self.sim.set_command(cmd)
        self.stats["accepted_commands"] += 1
        key = sec * 1_000_000_000 + nsec
        sent = self.published_at.get(key)
        if sent is not None:
            self.latency.add(time.perf_counter() - sent)
        if self.trace is not None:
            self.trace.mark(SIM_CMD, key)
        if stamp > self.latest_cmd_stamp:
            self.latest_cmd_stamp = stamp
        if self.waiting_for_first_command:
            self.waiting_for_first_command = False
            self.sim.watchdog.feed(self.sim.time)  # the watchdog starts at the first command
        if self.lockstep and self._command_for_this_tick():
            self._advance()
        self.housekeeping.run_one(self.next_tick_wall)  # a report only if it fits before the next tick

    def _command_for_this_tick(self) -> bool:
        return self.latest_cmd_stamp >= self.sim.time - STAMP_TOLERANCE_S

    # services ---------------------------------------------------------------
    def _on_push(self, req, resp):
        try:
            self.sim.apply_push((req.force.x, req.force.y, req.force.z), req.duration,
                                req.body or desc.BASE_BODY, (req.point.x, req.point.y, req.point.z))
            resp.success, resp.message = True, f"push {req.force.x:.1f},{req.force.y:.1f},{req.force.z:.1f} N"
        except ValueError as exc:
            resp.success, resp.message = False, str(exc)
        return resp

    def _on_reset(self, req, resp):
        self.sim.reset()
        self.latest_cmd_stamp = -math.inf
        self.published_at.clear()
        self.waiting_for_first_command = self.p.wait_for_first_command
        self.publish_tick()
        resp.success, resp.message = True, "reset to the stand keyframe"
        return resp

    def _on_step(self, req, resp):
        self.paused = bool(req.pause)
        if self.paused:
            self.pending_steps += int(req.steps)
        resp.success = True
        resp.message = "paused" if self.paused else "running"
        resp.sim_time = self.sim.time
        return resp

    # ticks ------------------------------------------------------------------
    def _may_advance(self) -> bool:
        return not self.waiting_for_first_command and (not self.paused or self.pending_steps > 0)

    def _on_timer(self) -> None:
        if not self._may_advance():
            now = time.perf_counter()
            if now >= self.next_held_publish:  # held (on its stand, or paused): the sensors keep coming, slower
                self.next_held_publish = now + 1.0 / self.p.held_publish_rate_hz
                self.publish_tick()
            return
        if self.lockstep:  # the command callback advances; this only resumes after a pause or a step request
            if self._command_for_this_tick():
                self._advance()
            return
        if not self._command_for_this_tick():
            self.stats["late_commands"] += 1  # this period runs on the previous command
        self._advance()

    def _on_lockstep_timeout(self) -> None:
        if self._may_advance():
            self.stats["lockstep_timeouts"] += 1
            self._advance()

    def _advance(self) -> None:
        """One control period of physics with the latest command, then the new tick's sensors."""
        if not self._may_advance():
            return
        if self.timeout_timer is not None:
            self.timeout_timer.reset()
        self.sim.step()
        if self.pending_steps:
            self.pending_steps -= 1
        self.stats["ticks"] += 1
        if self.viewer is not None:
            self._sync_viewer()
        self.publish_tick()

    def publish_tick(self) -> None:
        k = self.stats["ticks"]
        s = self.sim.sensors()
        stamp = to_ros_time(s.time)
        if k % self.clock_every == 0 or self.waiting_for_first_command:
            self.msg_clock.clock = stamp
            self.pub_clock.publish(self.msg_clock)
        imu = self.msg_imu
        imu.header.stamp = stamp
        g, a = s.gyro, s.accel
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = float(g[0]), float(g[1]), float(g[2])
        la = imu.linear_acceleration
        la.x, la.y, la.z = float(a[0]), float(a[1]), float(a[2])
        self.pub_imu.publish(imu)
        c = self.msg_contacts
        c.header.stamp = stamp
        sw = s.contacts
        c.left_toe, c.left_heel, c.right_toe, c.right_heel = bool(sw[0]), bool(sw[1]), bool(sw[2]), bool(sw[3])
        self.pub_contacts.publish(c)
        js = self.msg_js  # last: an estimator triggered by joint states has this tick's IMU and switches
        js.header.stamp = stamp
        js.position, js.velocity, js.effort = s.q.tolist(), s.dq.tolist(), s.tau.tolist()
        now = time.perf_counter()
        self.pub_js.publish(js)
        key = stamp.sec * 1_000_000_000 + stamp.nanosec
        self.published_at[key] = now
        if self.trace is not None:
            self.trace.mark(SIM_PUB, key)
        if len(self.published_at) > PUBLISH_TIMES_KEPT:
            del self.published_at[next(iter(self.published_at))]
        if self.p.publish_ground_truth and k % self.gt_every == 0:
            self._publish_ground_truth(self.sim.ground_truth(), stamp)

    def _publish_ground_truth(self, gt, stamp) -> None:
        o = self.msg_gt
        o.header.stamp = stamp
        pose = o.pose.pose
        pose.position.x, pose.position.y, pose.position.z = gt.base_pos.tolist()
        w, x, y, z = gt.base_quat_wxyz.tolist()
        pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = w, x, y, z
        rot = desc.quat_to_matrix_wxyz(gt.base_quat_wxyz)
        v_body, w_body = rot.T @ gt.base_linvel, rot.T @ gt.base_angvel  # REP: twist in child frame
        tw = o.twist.twist
        tw.linear.x, tw.linear.y, tw.linear.z = v_body.tolist()
        tw.angular.x, tw.angular.y, tw.angular.z = w_body.tolist()
        self.pub_gt.publish(o)
        self.msg_com.header.stamp = stamp
        p = self.msg_com.point
        p.x, p.y, p.z = gt.com_pos.tolist()
        self.pub_com.publish(self.msg_com)

    def publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        now = time.perf_counter()
        w0, s0 = self._rtf_ref
        self.stats["rtf"] = (self.sim.time - s0) / max(now - w0, 1e-9)
        self._rtf_ref = (now, self.sim.time)
        damping = self.sim.damping_active
        st = DiagnosticStatus(name="bruce_sim: actuators", hardware_id="mujoco")
        st.level = DiagnosticStatus.WARN if damping else DiagnosticStatus.OK
        st.message = ("damping: command watchdog" if self.sim.watchdog.stale(self.sim.time)
                      else "damping: commanded" if damping else "direct force")
        vals = {"sim_time": f"{self.sim.time:.3f}", "real_time_factor": f"{self.stats['rtf']:.3f}",
                "time_mode": self.p.time_mode, "terrain": self.p.terrain,
                "control_rate_hz": f"{self.p.control_rate_hz:.0f}",
                "ticks": str(self.stats["ticks"]),
                "lockstep_timeouts": str(self.stats["lockstep_timeouts"]),
                "late_commands": str(self.stats["late_commands"]),
                "rejected_commands": str(self.stats["rejected_commands"]),
                "future_commands": str(self.stats["future_commands"]),
                "accepted_commands": str(self.stats["accepted_commands"]),
                "watchdog_trips": str(self.sim.watchdog.trips),
                "push_active": str(self.sim.push_active), "paused": str(self.paused)}
        if self.latency.n:
            lat = self.latency
            p50, p99, p999 = lat.percentiles(50, 99, 99.9)
            vals["command_latency_ms_p50"] = f"{p50 * 1e3:.3f}"
            vals["command_latency_ms_p99"] = f"{p99 * 1e3:.3f}"
            vals["command_latency_ms_p999"] = f"{p999 * 1e3:.3f}"
            vals["command_latency_ms_max"] = f"{lat.max * 1e3:.3f}"
            vals["command_latency_over_2ms"] = str(lat.count_over(0.002))
            vals["command_latency_samples"] = str(lat.n)
        st.values = [KeyValue(key=k, value=v) for k, v in vals.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = ros_runtime.wall_stamp()  # diagnostics report the machine: the wall clock
        self.pub_diag.publish(arr)

    def run(self, stop) -> int:
        """The node's loop: its executor's callbacks (commands, services, the lockstep timeout) between the
        ticks, and the ticks at absolute deadlines of the wall clock (no drift; a late tick runs at once,
        behind by more than CATCH_UP_LIMIT_S the deadlines restart from now). A ROS timer at 2 ms was
        measured here to skip 2 % of its periods and to fire 4.3 ms apart at p99; these deadlines do not skip."""
        import rclpy

        executor = ros_runtime.make_executor()
        executor.add_node(self.node)
        ros_runtime.freeze_heap()
        next_t = time.perf_counter()
        try:
            while not stop.is_set() and rclpy.ok():
                now = time.perf_counter()
                if now >= next_t:
                    if self.trace is not None:
                        self.trace.mark(SIM_TICK, round(next_t * 1e9))  # key: the deadline (lateness)
                    self._on_timer()
                    next_t += self.wall_period
                    if next_t < now - CATCH_UP_LIMIT_S:
                        next_t = now
                    if not self.lockstep:
                        self.next_tick_wall = next_t
                    if time.perf_counter() >= next_t:  # catching up after a stall, tick after tick: a command
                        executor.spin_once(timeout_sec=0.0)  # that came meanwhile is taken first
                    continue
                executor.spin_once(timeout_sec=min(next_t - now, ros_runtime.SPIN_PERIOD_S))
        finally:
            ros_runtime.shutdown(executor, self.node)
            if self.trace is not None:
                self.trace.save(self.p.trace_file)
        return 0

    # viewer -----------------------------------------------------------------
    def _open_viewer(self):
        import os

        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            self.log.warning("viewer requested but no display is available; running headless")
            return None
        try:
            import mujoco.viewer

            return mujoco.viewer.launch_passive(self.sim.model, self.sim.data)
        except Exception as exc:  # no OpenGL
            self.log.warning(f"cannot open the MuJoCo viewer ({exc}); running headless")
            return None

    def _sync_viewer(self) -> None:
        if self.stats["ticks"] % 16 == 0:
            if not self.viewer.is_running():
                self.stop_event.set()  # the window was closed: stop the node
                return
            self.viewer.sync()


def main(argv=None) -> int:
    import rclpy
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    error = ros_runtime.check_parameters({NODE_NAME: SIM_PARAMS}, argv)
    if error:
        print(f"bruce_sim: parameter error: {error}", file=sys.stderr)
        return 2
    stop = ros_runtime.init(argv)
    remove_ros_args(argv)
    try:
        sim_node = SimNode(args=None)
    except ParameterError as exc:
        print(f"bruce_sim: parameter error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    sim_node.stop_event = stop
    if sim_node.lockstep:  # the real-time settings are for real time (as the launcher passes them): pinned and
        # under SCHED_FIFO a lockstep sim outruns its observers, and a lockstep run's figures do not depend on them
        sim_node.log.info("lockstep: cpu_affinity, sched_fifo_priority and lock_memory not applied")
    else:
        ros_runtime.apply_realtime(sim_node.p, sim_node.log)
    return sim_node.run(stop)


if __name__ == "__main__":
    raise SystemExit(main())
