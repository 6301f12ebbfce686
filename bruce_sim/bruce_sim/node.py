"""bruce_sim node: the MuJoCo robot behind the hardware driver's topics.

Publishes  /clock, /joint_states, /imu, /foot_contacts (publish_rate_hz),
           /sim/ground_truth (Odometry), /sim/com (PointStamped), /diagnostics
Subscribes /joint_commands (bruce_msgs/JointCommand)
Services   /sim/apply_push (bruce_msgs/ApplyPush), /sim/reset (std_srvs/Trigger),
           /sim/step (bruce_msgs/StepSim: pause, resume, step)

The physics loop runs on the main thread and owns time; rclpy callbacks are
served by an executor on a background thread, so spinning never blocks
``mj_step``. In lockstep mode the loop publishes tick k and advances only when
a command stamped >= t_k has arrived (or lockstep_timeout_s of wall time
passed, which is counted).
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections import deque

import numpy as np

from bruce_description import model as desc
from bruce_description import ros_runtime
from bruce_description.joint_command import CommandRejected, parse_command
from bruce_description.params import ParameterError, declare_and_load
from bruce_description.ros_runtime import reliable_qos
from bruce_description.rosenv import from_ros_time, to_ros_time

from .config import NODE_NAME, SIM_PARAMS
from .physics import SimPhysics

GROUND_TRUTH_DECIMATION = 5  # /sim/ground_truth at publish_rate / 5





class SimNode:
    """Owns an rclpy node and a SimPhysics; ``run()`` is the physics loop."""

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
        self.p = declare_and_load(self.node, SIM_PARAMS)
        self.sim = SimPhysics(self.p)
        self.lock = threading.Lock()  # guards self.sim between the loop and callbacks
        self.cmd_cond = threading.Condition()
        self.latest_cmd_stamp = -math.inf
        self.latency = deque(maxlen=5000)  # [s] of sim time, the last commands
        self.stats = {"lockstep_timeouts": 0, "rejected_commands": 0, "accepted_commands": 0,
                      "ticks": 0, "rtf": 0.0}
        self.paused = False
        self.pending_steps = 0
        self.waiting_for_first_command = self.p["wait_for_first_command"]
        self._stop = threading.Event()

        n = self.node
        self.pub_clock = n.create_publisher(Clock, "/clock", reliable_qos(10))
        self.pub_js = n.create_publisher(JointState, "joint_states", reliable_qos())
        self.pub_imu = n.create_publisher(Imu, "imu", reliable_qos())
        self.pub_contacts = n.create_publisher(FootContacts, "foot_contacts", reliable_qos())
        self.pub_gt = n.create_publisher(Odometry, "sim/ground_truth", reliable_qos())
        self.pub_com = n.create_publisher(PointStamped, "sim/com", reliable_qos())
        self.pub_diag = n.create_publisher(DiagnosticArray, "/diagnostics", reliable_qos(10))
        n.create_subscription(JointCommand, "joint_commands", self._on_command, reliable_qos())
        n.create_service(ApplyPush, "sim/apply_push", self._on_push)
        n.create_service(Trigger, "sim/reset", self._on_reset)
        n.create_service(StepSim, "sim/step", self._on_step)

        # Pre-allocated messages, filled in place every tick.
        self.msg_clock = Clock()
        self.msg_js = JointState(name=list(desc.JOINT_NAMES))
        self.msg_imu = Imu()
        self.msg_imu.header.frame_id = "imu_link"
        self.msg_imu.orientation_covariance[0] = -1.0  # no orientation: gyro + accelerometer only
        if self.p["sensor_noise"]:
            g, a = self.p["gyro_noise_std"] ** 2, self.p["accel_noise_std"] ** 2
            self.msg_imu.angular_velocity_covariance = [g, 0.0, 0.0, 0.0, g, 0.0, 0.0, 0.0, g]
            self.msg_imu.linear_acceleration_covariance = [a, 0.0, 0.0, 0.0, a, 0.0, 0.0, 0.0, a]
        self.msg_contacts = FootContacts()
        self.msg_gt = Odometry()
        self.msg_gt.header.frame_id = "world"
        self.msg_gt.child_frame_id = "base_link"
        self.msg_com = PointStamped()
        self.msg_com.header.frame_id = "world"
        self._rclpy = rclpy
        self.viewer = self._open_viewer() if self.p["viewer"] else None
        self.log.info(
            f"bruce_sim up: terrain={self.p['terrain']} mode={self.p['time_mode']} "
            f"rate={self.p['publish_rate_hz']:.0f} Hz dt={self.p['physics_dt']} "
            f"substeps={self.sim.substeps}")

    # callbacks (executor thread) ------------------------------------------
    def _on_command(self, msg) -> None:
        stamp = from_ros_time(msg.header.stamp)
        try:
            cmd = parse_command(msg.mode, msg.name, msg.position, msg.velocity, msg.effort,
                                msg.kp, msg.kd, stamp, self.p["kp_max"], self.p["kd_max"])
        except CommandRejected as exc:
            self.stats["rejected_commands"] += 1
            self.log.warning(f"rejected /joint_commands: {exc}", throttle_duration_sec=1.0)
            return
        with self.lock:
            self.sim.set_command(cmd)
        self.stats["accepted_commands"] += 1
        self.latency.append(self.sim.time - stamp)  # sensor stamp -> command arrival, in sim time
        with self.cmd_cond:
            self.latest_cmd_stamp = max(self.latest_cmd_stamp, stamp)
            self.cmd_cond.notify()

    def _on_push(self, req, resp):
        try:
            with self.lock:
                self.sim.apply_push((req.force.x, req.force.y, req.force.z), req.duration,
                                    req.body or desc.BASE_BODY, (req.point.x, req.point.y, req.point.z))
            resp.success, resp.message = True, f"push {req.force.x:.1f},{req.force.y:.1f},{req.force.z:.1f} N"
        except ValueError as exc:
            resp.success, resp.message = False, str(exc)
        return resp

    def _on_reset(self, req, resp):
        with self.lock:
            self.sim.reset()
        with self.cmd_cond:
            self.latest_cmd_stamp = -math.inf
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

    # loop (main thread) -----------------------------------------------------
    def publish_tick(self) -> None:
        with self.lock:
            s = self.sim.sensors()
            gt = self.sim.ground_truth() if (self.p["publish_ground_truth"] and
                                             self.stats["ticks"] % GROUND_TRUTH_DECIMATION == 0) else None
        stamp = to_ros_time(s.time)
        self.msg_clock.clock = stamp
        self.pub_clock.publish(self.msg_clock)
        imu = self.msg_imu
        imu.header.stamp = stamp
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = s.gyro.tolist()
        a = imu.linear_acceleration
        a.x, a.y, a.z = s.accel.tolist()
        self.pub_imu.publish(imu)
        c = self.msg_contacts
        c.header.stamp = stamp
        c.left_toe, c.left_heel, c.right_toe, c.right_heel = (bool(v) for v in s.contacts)
        self.pub_contacts.publish(c)
        js = self.msg_js  # last: an estimator triggered by joint states has this tick's IMU and switches
        js.header.stamp = stamp
        js.position, js.velocity, js.effort = s.q.tolist(), s.dq.tolist(), s.tau.tolist()
        self.pub_js.publish(js)
        if gt is not None:
            self._publish_ground_truth(gt, stamp)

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

        damping = self.sim.damping_active
        st = DiagnosticStatus(name="bruce_sim: actuators", hardware_id="mujoco")
        st.level = DiagnosticStatus.WARN if damping else DiagnosticStatus.OK
        st.message = ("damping: command watchdog" if self.sim.watchdog.stale(self.sim.time)
                      else "damping: commanded" if damping else "direct force")
        vals = {"sim_time": f"{self.sim.time:.3f}", "real_time_factor": f"{self.stats['rtf']:.3f}",
                "time_mode": self.p["time_mode"], "terrain": self.p["terrain"],
                "lockstep_timeouts": str(self.stats["lockstep_timeouts"]),
                "rejected_commands": str(self.stats["rejected_commands"]),
                "accepted_commands": str(self.stats["accepted_commands"]),
                "watchdog_trips": str(self.sim.watchdog.trips),
                "push_active": str(self.sim.push_active), "paused": str(self.paused)}
        if self.latency:
            lat = np.asarray(self.latency) * 1e3
            vals["command_latency_ms_p50"] = f"{np.percentile(lat, 50):.2f}"
            vals["command_latency_ms_p99"] = f"{np.percentile(lat, 99):.2f}"
        st.values = [KeyValue(key=k, value=v) for k, v in vals.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = to_ros_time(self.sim.time)
        self.pub_diag.publish(arr)

    def run(self) -> None:
        lockstep = self.p["time_mode"] == "lockstep"
        period = self.sim.control_period
        wall_period = period / self.p["real_time_factor"]
        diag_every = max(1, round(1.0 / (self.p["diagnostics_rate_hz"] * period)))
        timeout = self.p["lockstep_timeout_s"]
        next_wall = time.perf_counter()
        rtf_wall, rtf_sim = next_wall, self.sim.time
        while not self._stop.is_set() and self._rclpy.ok():
            if self.paused and self.pending_steps == 0:
                time.sleep(0.01)
                next_wall = time.perf_counter()
                continue
            t_k = self.sim.time
            self.publish_tick()
            if self.waiting_for_first_command:
                self.waiting_for_first_command = self.stats["accepted_commands"] == 0
                if self.waiting_for_first_command:
                    next_wall += wall_period
                    time.sleep(max(0.0, next_wall - time.perf_counter()))
                    continue
                with self.lock:  # start the watchdog at the first command, not at the last reset
                    self.sim.watchdog.feed(self.sim.time)
            if lockstep:
                with self.cmd_cond:
                    if not self.cmd_cond.wait_for(lambda t=t_k: self.latest_cmd_stamp >= t - 1e-9, timeout):
                        self.stats["lockstep_timeouts"] += 1
            with self.lock:
                self.sim.step()
            if self.pending_steps:
                self.pending_steps -= 1
            self.stats["ticks"] += 1
            if self.viewer is not None:
                self._sync_viewer()
            if self.stats["ticks"] % diag_every == 0:
                now = time.perf_counter()
                self.stats["rtf"] = (self.sim.time - rtf_sim) / max(now - rtf_wall, 1e-9)
                rtf_wall, rtf_sim = now, self.sim.time
                self.publish_diagnostics()
            if not lockstep:
                next_wall += wall_period
                delay = next_wall - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                elif delay < -0.1:  # fell far behind (e.g. suspended): do not try to catch up
                    next_wall = time.perf_counter()

    def stop(self) -> None:
        self._stop.set()
        with self.cmd_cond:
            self.cmd_cond.notify_all()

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
                self.stop()
                return
            with self.lock:
                self.viewer.sync()


def main(argv=None) -> int:
    import rclpy
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    stop = ros_runtime.init(argv)
    remove_ros_args(argv)
    try:
        sim_node = SimNode(args=None)
    except ParameterError as exc:
        print(f"bruce_sim: parameter error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    sim_node._stop = stop  # SIGINT/SIGTERM end the physics loop
    executor = ros_runtime.make_executor()
    executor.add_node(sim_node.node)
    spin = threading.Thread(target=ros_runtime.spin_until_stopped, args=(executor, stop),
                            name="bruce_sim-executor", daemon=True)
    spin.start()
    try:
        sim_node.run()
    finally:
        sim_node.stop()
        spin.join(timeout=5.0)  # the executor thread is out of spin_once before the node goes
        ros_runtime.shutdown(executor, sim_node.node)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
