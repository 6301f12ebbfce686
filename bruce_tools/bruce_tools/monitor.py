"""Topic monitor: message rates and the latest values of the robot's streams."""

from __future__ import annotations

import time

TOPICS = {
    "/clock": ("rosgraph_msgs.msg", "Clock"),
    "/joint_states": ("sensor_msgs.msg", "JointState"),
    "/imu": ("sensor_msgs.msg", "Imu"),
    "/foot_contacts": ("bruce_msgs.msg", "FootContacts"),
    "/joint_commands": ("bruce_msgs.msg", "JointCommand"),
    "/robot_state": ("bruce_msgs.msg", "RobotState"),
    "/controller_status": ("bruce_msgs.msg", "ControllerStatus"),
    "/sim/ground_truth": ("nav_msgs.msg", "Odometry"),
    "/diagnostics": ("diagnostic_msgs.msg", "DiagnosticArray"),
}


class TopicMonitor:
    def __init__(self, node, topics: dict = TOPICS):
        import importlib

        from bruce_common.ros_runtime import sensor_qos as _qos  # best effort: matches every writer

        self.node = node
        self.counts = {t: 0 for t in topics}
        self.window = {t: 0 for t in topics}
        self.last = {}
        self._t_window = time.monotonic()
        self.rates = {t: 0.0 for t in topics}
        self.diagnostics = {}  # latest DiagnosticStatus per name
        for topic, (module, name) in topics.items():
            cls = getattr(importlib.import_module(module), name)
            node.create_subscription(cls, topic, self._make_cb(topic), _qos())

    def add(self, topic: str, type_spec) -> None:
        import importlib

        from bruce_common.ros_runtime import sensor_qos

        module, name = type_spec
        self.counts[topic], self.window[topic], self.rates[topic] = 0, 0, 0.0
        cls = getattr(importlib.import_module(module), name)
        self.node.create_subscription(cls, topic, self._make_cb(topic), sensor_qos())

    def sim_time(self) -> float:
        c = self.last.get("/clock")
        return 0.0 if c is None else c.clock.sec + c.clock.nanosec * 1e-9

    def _make_cb(self, topic):
        def cb(msg):
            self.counts[topic] += 1
            self.window[topic] += 1
            self.last[topic] = msg
            if topic == "/diagnostics":
                for st in msg.status:
                    self.diagnostics[st.name] = st
        return cb

    def update_rates(self) -> None:
        now = time.monotonic()
        dt = max(now - self._t_window, 1e-6)
        self.rates = {t: n / dt for t, n in self.window.items()}
        self.window = {t: 0 for t in self.window}
        self._t_window = now

    def summary_lines(self) -> list[str]:
        lines = [f"{'topic':20s} {'rate [Hz]':>10s} {'count':>8s}  latest"]
        for topic in self.counts:
            lines.append(f"{topic:20s} {self.rates[topic]:10.1f} {self.counts[topic]:8d}  {self._describe(topic)}")
        return lines

    def _describe(self, topic: str) -> str:
        msg = self.last.get(topic)
        if msg is None:
            return "-"
        if topic == "/clock":
            return f"t = {msg.clock.sec + msg.clock.nanosec * 1e-9:.3f} s"
        if topic == "/joint_states":
            return "q[knee_r, knee_l] = %.3f, %.3f rad; tau = %.2f, %.2f N m" % (
                msg.position[3], msg.position[8], msg.effort[3], msg.effort[8])
        if topic == "/imu":
            a = msg.linear_acceleration
            return f"accel = ({a.x:.2f}, {a.y:.2f}, {a.z:.2f}) m/s^2"
        if topic == "/foot_contacts":
            return (f"L toe/heel {int(msg.left_toe)}{int(msg.left_heel)}  "
                    f"R toe/heel {int(msg.right_toe)}{int(msg.right_heel)}")
        if topic == "/joint_commands":
            return f"mode {msg.mode}, kp {msg.kp[0] if msg.kp else 0:.0f}"
        if topic == "/robot_state":
            p = msg.base_pose.position
            return (f"{'valid' if msg.valid else 'INVALID ' + msg.reason}, base = ({p.x:.3f}, {p.y:.3f}, {p.z:.3f}) m, "
                    f"DCM = ({msg.dcm.x:.3f}, {msg.dcm.y:.3f}) m")
        if topic == "/controller_status":
            return f"mode {msg.mode} ({msg.reason}), tick {msg.tick_time_us:.0f} us, QP {msg.qp_solve_time_us:.0f} us"
        if topic == "/footstep_plan":
            f = msg.footholds[0] if msg.footholds else None
            return (f"stance {'L' if msg.stance_side == 0 else 'R'}, T* {msg.step_duration:.3f} s, "
                    f"step {msg.step_count}" + (f", next foothold ({f.x:.3f}, {f.y:.3f})" if f else ""))
        if topic == "/sim/ground_truth":
            p = msg.pose.pose.position
            return f"base = ({p.x:.3f}, {p.y:.3f}, {p.z:.3f}) m"
        if topic == "/diagnostics":
            return "; ".join(f"{s.name}: {s.message}" for s in self.diagnostics.values())
        return "ok"

    def diagnostics_values(self, prefix: str = "bruce_sim") -> dict:
        """Key/values of the latest diagnostics of the statuses whose name starts with prefix."""
        return {kv.key: kv.value for name, st in self.diagnostics.items() if name.startswith(prefix)
                for kv in st.values}
