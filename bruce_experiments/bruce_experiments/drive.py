"""A scripted user on a launched graph: request STANDING, hold, request WALKING, drive /cmd_vel, watch.

What a person does with `bruce launch ...` and `bruce teleop`, as code: it starts the graph of a profile
(sim in real time or lockstep, fake-hw, ...), waits until the controller is STANDING, stands ``stand_s``
of the robot's time, requests WALKING and publishes ``cmd`` on /cmd_vel for ``walk_s``, then reports:
whether the controller ever left STANDING/WALKING (a fall, a fault), the distance walked (from /odom, the
estimate: the hardware has no ground truth) and the mode at the end. Used by the real-time and fake-hw
tests and by `bruce bench perf`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

CMD_PERIOD_S = 0.05  # /cmd_vel re-sent at 20 Hz, as teleop does
STAND_RETRY_S = 0.5  # a refused STANDING request is asked again after this [s]


@dataclass
class DriveResult:
    reached_standing: bool = False
    modes: list = field(default_factory=list)  # (wall s since start, mode) at every change
    reasons: list = field(default_factory=list)
    distance_m: float = 0.0  # along the heading at the walk's start, from /odom
    lateral_m: float = 0.0
    mode_at_end: int | None = None
    walked_s: float = 0.0  # the robot's time spent walking [s]
    dead_nodes: list = field(default_factory=list)

    @property
    def failed(self) -> bool:
        return any(m >= 3 for _t, m in self.modes) or bool(self.dead_nodes)


def drive(specs, stand_s: float = 10.0, walk_s: float = 20.0, cmd=(0.2, 0.0, 0.0), log_dir: Path | None = None,
          wall_timeout_s: float = 180.0, progress=None) -> DriveResult:
    """Run the graph ``specs`` (bruce_bringup.graph.graph_specs) under the scripted user."""
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.node import Node

    from bruce_bringup.launcher import Launcher
    from bruce_common.ros_runtime import reliable_qos
    from bruce_msgs.msg import ControllerStatus
    from bruce_msgs.srv import SetMode

    res = DriveResult()
    launcher = Launcher(specs, log_dir=log_dir, quiet=True)
    launcher.start()
    rclpy.init()
    node = Node("bruce_drive")
    st, odom = {}, {}
    t0 = time.monotonic()

    def on_status(m):
        if not res.modes or res.modes[-1][1] != m.mode:
            res.modes.append((round(time.monotonic() - t0, 2), int(m.mode)))
            res.reasons.append(m.reason)
        st["m"] = m

    def on_odom(m):
        odom["t"] = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        odom["p"] = (m.pose.pose.position.x, m.pose.pose.position.y)
        o = m.pose.pose.orientation
        odom["yaw"] = math.atan2(2 * (o.w * o.z + o.x * o.y), 1 - 2 * (o.y * o.y + o.z * o.z))

    node.create_subscription(ControllerStatus, "controller_status", on_status, reliable_qos(10))
    node.create_subscription(Odometry, "odom", on_odom, reliable_qos(10))
    pub = node.create_publisher(Twist, "cmd_vel", reliable_qos(10))
    client = node.create_client(SetMode, "controller/set_mode")
    twist = Twist()
    twist.linear.x, twist.linear.y, twist.angular.z = (float(v) for v in cmd)
    phase, t_phase, start, last_cmd = "wait", None, None, 0.0
    request, retry_at = None, 0.0
    try:
        while time.monotonic() - t0 < wall_timeout_s:
            rclpy.spin_once(node, timeout_sec=0.01)
            if launcher.dead():
                res.dead_nodes = launcher.dead()
                break
            m, t = st.get("m"), odom.get("t")
            if m is None or t is None:
                continue
            if m.mode >= ControllerStatus.MODE_DAMPING:
                break  # fell or faulted: the result says so
            if phase == "wait":
                if m.mode == ControllerStatus.MODE_STANDING:
                    res.reached_standing, phase, t_phase = True, "stand", t
                elif (client.service_is_ready() and m.mode == ControllerStatus.MODE_IDLE
                      and (request is None or request.done()) and time.monotonic() >= retry_at):
                    # one request at a time, a refused one retried after a while: the controller refuses
                    # while its estimate is not valid yet (a request every spin flooded it: 100 Hz)
                    request = client.call_async(SetMode.Request(mode=ControllerStatus.MODE_STANDING))
                    retry_at = time.monotonic() + STAND_RETRY_S
            elif phase == "stand" and t - t_phase >= stand_s and client.service_is_ready():
                client.call_async(SetMode.Request(mode=ControllerStatus.MODE_WALKING))
                phase, t_phase, start = "walk", t, (odom["p"], odom["yaw"])
            elif phase == "walk":
                now = time.monotonic()
                if now - last_cmd >= CMD_PERIOD_S:
                    pub.publish(twist)
                    last_cmd = now
                res.walked_s = t - t_phase
                if res.walked_s >= walk_s:
                    break
            if progress is not None:
                progress(phase, t)
        if start is not None and "p" in odom:
            (x0, y0), yaw = start
            dx, dy = odom["p"][0] - x0, odom["p"][1] - y0
            res.distance_m = math.cos(yaw) * dx + math.sin(yaw) * dy
            res.lateral_m = -math.sin(yaw) * dx + math.cos(yaw) * dy
        res.mode_at_end = int(st["m"].mode) if st.get("m") else None
        if phase == "walk":
            pub.publish(Twist())
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        launcher.shutdown()
    return res
