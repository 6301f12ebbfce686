"""bruce_estimator node: /joint_states + /imu + /foot_contacts -> /robot_state, /odom.

One estimate per /joint_states sample (the sim publishes the IMU and the foot
switches of a tick before its joint states; the hardware driver publishes
joint states at the bus rate), using the latest IMU and foot-switch samples.
A wall-clock watchdog flags the state invalid when inputs stop (the sim's
clock stops with it, so sim time cannot be used for that).
"""

from __future__ import annotations

import time

import numpy as np

from bruce_description import model as desc
from bruce_description import ros_runtime
from bruce_description.params import declare_and_load
from bruce_description.rosenv import from_ros_time

from .config import ESTIMATOR_PARAMS, NODE_NAME
from .core import ComplementaryEstimator, EstimatorSample

STALE_CHECK_HZ = 50.0


class EstimatorNode:
    def __init__(self):
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.clock import Clock, ClockType
        from rclpy.node import Node
        from sensor_msgs.msg import Imu, JointState

        from bruce_description.ros_runtime import reliable_qos as _qos
        from bruce_msgs.msg import FootContacts, RobotState

        self.node = Node(NODE_NAME)
        self.log = self.node.get_logger()
        self.p = declare_and_load(self.node, ESTIMATOR_PARAMS)
        self.core = ComplementaryEstimator(self.p)
        n = self.node
        self.imu = None
        self.contacts = np.zeros(4, dtype=bool)
        self.have_contacts = False
        self.last_input_wall: float | None = None
        self.count = 0
        self.tick_us: list[float] = []
        self.pub_state = n.create_publisher(RobotState, "robot_state", _qos())
        self.pub_odom = n.create_publisher(Odometry, "odom", _qos(10))
        self.pub_diag = n.create_publisher(DiagnosticArray, "/diagnostics", _qos(10))
        n.create_subscription(Imu, "imu", self._on_imu, _qos())
        n.create_subscription(FootContacts, "foot_contacts", self._on_contacts, _qos())
        n.create_subscription(JointState, "joint_states", self._on_joints, _qos())
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        n.create_timer(1.0 / STALE_CHECK_HZ, self._check_stale, clock=steady)
        n.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.msg = RobotState()
        self.msg.header.frame_id = "odom"
        self.msg.joint_name = list(desc.JOINT_NAMES)
        self.odom = Odometry()
        self.odom.header.frame_id = "odom"
        self.odom.child_frame_id = "base_link"
        self._index = None
        # Wall-clock watchdog for a dead input stream; on sim time a lockstep sim can stall
        # for longer than the robot's input timeout without anything being wrong.
        sim_time = self.node.get_parameter("use_sim_time").value
        self.wall_timeout = self.p["sim_time_wall_timeout_s"] if sim_time else self.p["input_timeout_s"]

    def _on_imu(self, msg) -> None:
        self.imu = (np.array([msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z]),
                    np.array([msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z]))

    def _on_contacts(self, msg) -> None:
        self.contacts[:] = (msg.left_toe, msg.left_heel, msg.right_toe, msg.right_heel)
        self.have_contacts = True

    def _on_joints(self, msg) -> None:
        if self.imu is None or not self.have_contacts:
            return
        if self._index is None or len(msg.name) != desc.N_JOINTS:
            try:
                self._index = np.array([list(msg.name).index(j) for j in desc.JOINT_NAMES])
            except ValueError:
                self.log.warning("joint_states without the robot's joints: ignored", throttle_duration_sec=1.0)
                self._index = None
                return
        t0 = time.perf_counter()
        q = np.asarray(msg.position)[self._index]
        dq = np.asarray(msg.velocity)[self._index]
        sample = EstimatorSample(from_ros_time(msg.header.stamp), q, dq, self.imu[0], self.imu[1], self.contacts)
        rejected = self.core.rejected_samples
        est = self.core.update(sample)
        if self.core.rejected_samples != rejected:
            self.log.warning("rejected a sample with NaN/inf", throttle_duration_sec=1.0)
            return
        self.last_input_wall = time.monotonic()
        self._publish(est, msg.header.stamp)
        self.tick_us.append((time.perf_counter() - t0) * 1e6)
        if len(self.tick_us) > 5000:
            del self.tick_us[:2500]

    def _publish(self, est, stamp) -> None:
        m = self.msg
        m.header.stamp = stamp
        m.valid, m.reason = bool(est.valid), est.reason
        p, o = m.base_pose.position, m.base_pose.orientation
        p.x, p.y, p.z = est.base_pos.tolist()
        o.w, o.x, o.y, o.z = est.base_quat_wxyz.tolist()
        lv, av = m.base_twist.linear, m.base_twist.angular
        lv.x, lv.y, lv.z = est.base_linvel.tolist()
        av.x, av.y, av.z = est.base_angvel.tolist()
        m.q, m.dq = est.q.tolist(), est.dq.tolist()
        m.left_contact, m.right_contact = bool(est.contact["l"]), bool(est.contact["r"])
        m.com_position.x, m.com_position.y, m.com_position.z = est.com_pos.tolist()
        m.com_velocity.x, m.com_velocity.y, m.com_velocity.z = est.com_vel.tolist()
        m.dcm.x, m.dcm.y = est.dcm.tolist()
        m.dcm.z = float(est.com_height)
        m.omega = float(est.omega)
        self.pub_state.publish(m)
        self.count += 1
        if self.count % self.p["odom_decimation"] == 0:
            od = self.odom
            od.header.stamp = stamp
            od.pose.pose = m.base_pose
            rot = est.base_rot  # REP-105: twist in the child (base) frame
            v_b, w_b = rot.T @ est.base_linvel, rot.T @ est.base_angvel
            od.twist.twist.linear.x, od.twist.twist.linear.y, od.twist.twist.linear.z = v_b.tolist()
            od.twist.twist.angular.x, od.twist.twist.angular.y, od.twist.twist.angular.z = w_b.tolist()
            self.pub_odom.publish(od)

    def _check_stale(self) -> None:
        timeout = self.wall_timeout
        if self.last_input_wall is None or time.monotonic() - self.last_input_wall <= timeout:
            return
        st = self.core.state
        if st.valid or not st.reason.startswith("inputs stale"):
            self.core.invalidate(f"inputs stale for more than {timeout:.3f} s")
            self.log.warning(st.reason)
        self._publish(st, self.msg.header.stamp)

    def _publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        st = self.core.state
        d = DiagnosticStatus(name="bruce_estimator: state", hardware_id="estimator")
        d.level = DiagnosticStatus.OK if st.valid else DiagnosticStatus.ERROR
        d.message = "valid" if st.valid else st.reason
        ticks = np.asarray(self.tick_us[-1000:]) if self.tick_us else np.zeros(1)
        d.values = [KeyValue(key=k, value=v) for k, v in {
            "estimates": str(self.count), "rejected_samples": str(self.core.rejected_samples),
            "update_us_p50": f"{np.percentile(ticks, 50):.1f}", "update_us_p99": f"{np.percentile(ticks, 99):.1f}",
            "left_contact": str(st.contact["l"]), "right_contact": str(st.contact["r"])}.items()]
        arr = DiagnosticArray(status=[d])
        arr.header.stamp = self.msg.header.stamp
        self.pub_diag.publish(arr)


def main(argv=None) -> int:
    return ros_runtime.node_main(EstimatorNode, NODE_NAME, argv)


if __name__ == "__main__":
    raise SystemExit(main())
