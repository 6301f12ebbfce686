"""bruce-state-publisher: the robot_state_publisher role, in Python on Pinocchio's forward kinematics.

Publishes  /robot_description (std_msgs/String, the URDF; reliable, transient local)
           /tf_static (tf2_msgs/TFMessage; transient local): the URDF's fixed joints (IMU, toe, heel, sole,
                      ankle frames), once
           /tf (tf2_msgs/TFMessage) at publish_rate_hz: odom -> base_link from /odom, and parent -> child of
                      every movable joint from /joint_states (stamped with their messages' stamps); with
                      source:=robot_state both from the estimator's /robot_state (base only while it is valid)
           /footstep_markers (visualization_msgs/MarkerArray) at marker_rate_hz, from /footstep_plan
Reads      /joint_states, /odom, /footstep_plan through polled subscriptions (best effort, depth 1, on a node
           no executor spins: nothing runs when a 500 Hz message arrives; one steady timer takes the newest).

Cost per /tf: Pinocchio's forward kinematics (liMi of every joint, ~15 us) and the numbers written into a
serialized TFMessage (bruce_viz.tfcdr, ~35 us): no Python message is built or converted per publish.

A /tf goes out only when a new joint state came since the last one (no repeated stamps), and holds
odom -> base_link only while /odom is fresh. Values that are not finite are never published.
"""

from __future__ import annotations

import math
import time

import numpy as np

from bruce_common import ros_runtime
from bruce_common.params import declare_and_load
from bruce_description.joint_order import JointOrder, JointOrderError

from .config import STATE_PUBLISHER_NODE, STATE_PUBLISHER_PARAMS
from .markers import plan_markers
from .polling import Poller, best_effort, latched
from .robot import KinematicTree, urdf_text
from .tfcdr import TfCdr


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class StatePublisher:
    def __init__(self):
        from geometry_msgs.msg import TransformStamped
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String
        from visualization_msgs.msg import MarkerArray

        from bruce_msgs.msg import FootstepPlan, RobotState
        from tf2_msgs.msg import TFMessage

        self.node = n = Node(STATE_PUBLISHER_NODE)
        self.log = n.get_logger()
        self.p = p = declare_and_load(n, STATE_PUBLISHER_PARAMS)
        self.urdf = urdf_text(p.urdf_file)
        self.tree = KinematicTree(self.urdf)
        self.pub_description = n.create_publisher(String, "robot_description", latched())
        self.pub_static = n.create_publisher(TFMessage, "/tf_static", latched())
        self.pub_tf = n.create_publisher(TFMessage, "/tf", ros_runtime.reliable_qos(10))
        self.pub_markers = n.create_publisher(MarkerArray, "footstep_markers", ros_runtime.reliable_qos(10))
        self.poller = Poller(STATE_PUBLISHER_NODE + "_inputs")
        self.from_state = p.source == "robot_state"
        if self.from_state:
            self.in_state = self.poller.subscribe(RobotState, "robot_state", best_effort(1))
        else:
            self.in_joints = self.poller.subscribe(JointState, "joint_states", best_effort(1))
            self.in_odom = self.poller.subscribe(Odometry, "odom", best_effort(1))
        self.in_plan = self.poller.subscribe(FootstepPlan, "footstep_plan", best_effort(1))
        self._TransformStamped = TransformStamped
        # /tf as serialized messages updated in place: with odom -> base first, and without it (stale /odom)
        legs = [(j.parent, j.child) for j in self.tree.movable]
        self.tf_full = TfCdr([(p.odom_frame, self.tree.root)] + legs)
        self.tf_legs = TfCdr(legs)
        self._order = JointOrder(self.tree.joint_names)
        self._last_js_stamp = None
        self.odom = None
        self.odom_received = -math.inf
        self.yaw = 0.0
        self.stats = {"tf": 0, "markers": 0, "rejected_joint_states": 0, "non_finite": 0}
        self.pub_description.publish(String(data=self.urdf))
        self.pub_static.publish(self._static())
        # one timer (each wake-up of an rclpy timer costs ~0.2 ms): the markers every marker_every-th tick
        self.marker_every = (max(1, round(p.publish_rate_hz / p.marker_rate_hz)) if p.marker_rate_hz > 0
                             else 0)
        self.ticks = 0
        n.create_timer(1.0 / p.publish_rate_hz, self.tick, clock=ros_runtime.steady_clock())
        self.log.info(f"{STATE_PUBLISHER_NODE} up: {len(self.tree.movable)} joints on /tf at "
                      f"{p.publish_rate_hz:.0f} Hz, {len(self.tree.fixed)} fixed frames on /tf_static")

    def _static(self):
        from tf2_msgs.msg import TFMessage

        out = TFMessage()
        for parent, child, xyz, quat in self.tree.fixed_transforms():
            t = self._TransformStamped()  # stamp 0: a static transform holds at every time
            t.header.frame_id, t.child_frame_id = parent, child
            self._set(t, xyz, quat)
            out.transforms.append(t)
        return out

    @staticmethod
    def _set(t, xyz, quat) -> None:
        tr, r = t.transform.translation, t.transform.rotation
        tr.x, tr.y, tr.z = float(xyz[0]), float(xyz[1]), float(xyz[2])
        r.x, r.y, r.z, r.w = quat

    def _joint_positions(self, names, positions):
        try:
            (q,) = self._order.take(names, positions)
        except JointOrderError as exc:
            self.stats["rejected_joint_states"] += 1
            self.log.warning(f"{exc} (the URDF's): no /tf", throttle_duration_sec=5.0)
            return None
        if not np.all(np.isfinite(q)):
            self.stats["non_finite"] += 1
            return None
        return q

    def tick(self) -> None:
        self.publish_tf()
        self.ticks += 1
        if self.marker_every and self.ticks % self.marker_every == 0:
            self.publish_markers()

    def publish_tf(self) -> None:
        base = None  # (stamp, pose) of odom -> base
        if self.from_state:
            msg = self.in_state.take()
            if msg is None:
                return
            names, positions = msg.joint_name, msg.q
            if msg.valid:
                base = (msg.header.stamp, msg.base_pose)
        else:
            odom = self.in_odom.take()
            if odom is not None:
                self.odom, self.odom_received = odom, time.monotonic()
            msg = self.in_joints.take()
            if msg is None:
                return
            names, positions = msg.name, msg.position
            if self.odom is not None and time.monotonic() - self.odom_received <= self.p.odom_timeout_s:
                base = (self.odom.header.stamp, self.odom.pose.pose)
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if stamp == self._last_js_stamp:
            return
        q = self._joint_positions(names, positions)
        if q is None:
            return
        self._last_js_stamp = stamp
        out, first = self.tf_legs, 0
        if base is not None and self._set_base(self.tf_full, *base):
            out, first = self.tf_full, 1
            self.yaw = _yaw(base[1].orientation)
        for k, pose in enumerate(self.tree.movable_poses(q)):
            if not out.set(first + k, stamp[0], stamp[1], pose):
                self.stats["non_finite"] += 1
                return
        self.pub_tf.publish(out.data())
        self.stats["tf"] += 1

    def _set_base(self, tf: TfCdr, stamp, pose) -> bool:
        p, o = pose.position, pose.orientation
        norm = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
        if not norm > 1e-6 or not tf.set(0, stamp.sec, stamp.nanosec,
                                         (p.x, p.y, p.z, o.x / norm, o.y / norm, o.z / norm, o.w / norm)):
            self.stats["non_finite"] += 1
            return False
        return True

    def publish_markers(self) -> None:
        plan = self.in_plan.take()
        if plan is None:
            return
        self.pub_markers.publish(plan_markers(plan, self.yaw))
        self.stats["markers"] += 1

    def on_shutdown(self) -> None:
        """While the context is alive (ros_runtime.run_node calls it before the shutdown)."""
        self.poller.destroy()


def main(argv=None) -> int:
    return ros_runtime.node_main(StatePublisher, STATE_PUBLISHER_NODE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
