"""bruce_estimator node: /joint_states + /imu + /foot_contacts -> /robot_state, /odom, /diagnostics.

One estimate per /joint_states sample (the hardware driver publishes joint states at the control rate), with
the latest IMU and foot-switch samples; with ``sync_inputs_by_stamp`` (the sim profile: the sim stamps a tick's
three messages alike, but DDS may deliver them in any order) with those of the joint state's stamp, the joint
state held until they are in. The RobotState carries the joint state's stamp. A watchdog on the robot's time
(the node clock: /clock with use_sim_time, else the system clock) flags the state invalid when the
joint input stops; in lockstep a stalled sim stalls that clock too.
"""

from __future__ import annotations

import time

import numpy as np

from bruce_common import cdr, ros_runtime
from bruce_common.params import declare_and_load
from bruce_common.timing import (
    CTRL_CONTACTS,
    CTRL_IMU,
    CTRL_JOINTS,
    GapMeter,
    Housekeeping,
    RateGate,
    Rolling,
    StaleWatch,
)
from bruce_description import model as desc
from bruce_description.joint_order import JointOrder, JointOrderError
from bruce_description.state import stamp_seconds, state_to_msg

from .config import ESTIMATOR_PARAMS, NODE_NAME
from .core import ComplementaryEstimator, EstimatorSample

STALE_CHECK_HZ = 50.0
DIAGNOSTICS_RATE_HZ = 1.0
TICKS_KEPT = 2000


def _ns(sec: int, nanosec: int) -> int:
    """A stamp in integer nanoseconds (exact comparison of the sim's tick stamps)."""
    return sec * 1_000_000_000 + nanosec


class EstimatorNode:
    def __init__(self, composed: bool = False, housekeeping: Housekeeping | None = None):
        """``composed``: in bruce-control, where ``on_estimate`` takes every estimate, /robot_state is published
        at composed_state_rate_hz only (a stand-alone estimator publishes every estimate). ``housekeeping``: the
        process's scheduler of the periodic reports (default: this node's timers)."""
        from builtin_interfaces.msg import Time
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.node import Node
        from sensor_msgs.msg import Imu, JointState

        from bruce_common.ros_runtime import reliable_qos as _qos
        from bruce_msgs.msg import FootContacts, RobotState

        self.node = n = Node(NODE_NAME)
        self.log = n.get_logger()
        self.p = declare_and_load(n, ESTIMATOR_PARAMS)
        self.core = ComplementaryEstimator(self.p)
        self.gyro = np.zeros(3)
        self.accel = np.zeros(3)
        self.have_imu = False
        self.contacts = np.zeros(4, dtype=bool)
        self.have_contacts = False
        self.imu_ns = self.contacts_ns = -1  # the stamps of the latest IMU and foot-switch samples
        self._pending = None  # sync_inputs_by_stamp: a joint state waiting for its stamp's IMU / foot switches
        self.last_input_time: float | None = None
        self.input_watch = StaleWatch(self.p.input_timeout_s)  # this process's own stall is not a silent input
        self.input_wall_time = 0.0
        self.count = 0
        self.joint_gaps = GapMeter()  # the longest wall-clock time between two joint states received
        self.tick_us = Rolling(TICKS_KEPT)
        self.pub_state = n.create_publisher(RobotState, "robot_state", _qos())
        self.pub_odom = n.create_publisher(Odometry, "odom", _qos(10))
        self.pub_diag = n.create_publisher(DiagnosticArray, "/diagnostics", _qos(10))
        # raw subscriptions: the fields are read from the CDR bytes (bruce_common.cdr), not converted into
        # Python messages (saves 10-40 us a message); an unexpected layout falls back to rclpy's conversion
        # best-effort readers take the hardware's best-effort sensor streams (and a reliable writer's)
        depth = self.p.sensor_queue_depth
        sensor = _qos(depth) if self.p.sensor_qos_reliable else ros_runtime.sensor_qos(depth)
        n.create_subscription(Imu, "imu", self._on_imu_raw, sensor, raw=True)
        n.create_subscription(FootContacts, "foot_contacts", self._on_contacts_raw, sensor, raw=True)
        n.create_subscription(JointState, "joint_states", self._on_joints_raw, sensor, raw=True)
        self._types = {"imu": Imu, "contacts": FootContacts, "joints": JointState}
        self._Time = Time
        self._js_reader = cdr.NamedArrays(2, with_u8=False)  # positions, velocities (no efforts)
        steady = ros_runtime.steady_clock()
        n.create_timer(1.0 / STALE_CHECK_HZ, self._check_stale, clock=steady)
        (housekeeping or Housekeeping(n)).every(1.0 / DIAGNOSTICS_RATE_HZ, self._publish_diagnostics)
        self.msg = RobotState()
        self.msg.header.frame_id = "odom"
        self.msg.joint_name = list(desc.JOINT_NAMES)
        state_to_msg(self.core.state, self.msg)  # its compiled quaternion kernel loaded now, not at the first estimate
        self.odom = Odometry()
        self.odom.header.frame_id = "odom"
        self.odom.child_frame_id = "base_link"
        self._order = JointOrder()  # the message's joints in the model's order
        self.rejected_joint_states = 0  # without the robot's joints, or with arrays of another length
        self.DiagnosticArray = DiagnosticArray
        self.trace = None  # a container's EventTrace (trace_file): the raw callbacks' arrival times
        self.on_estimate = None  # a container's in-process consumer: called with each estimate, first
        self.on_repeat = None  # ... and when a sample repeats the last instant (nothing new to estimate)
        self.publish_gate = RateGate(self.p.composed_state_rate_hz) if composed else None

    def _fallback(self, kind: str, data: bytes):
        from rclpy.serialization import deserialize_message

        return deserialize_message(data, self._types[kind])

    def _on_imu_raw(self, data: bytes) -> None:
        if self.trace is not None:
            self.trace.mark(CTRL_IMU)
        try:
            sec, nsec, self.gyro, self.accel = cdr.read_imu(data)
        except cdr.CdrError:
            self._on_imu(self._fallback("imu", data))
            return
        self.have_imu = True
        self.imu_ns = _ns(sec, nsec)
        self._release()

    def _on_contacts_raw(self, data: bytes) -> None:
        if self.trace is not None:
            self.trace.mark(CTRL_CONTACTS)
        try:
            sec, nsec, c = cdr.read_foot_contacts(data)
        except cdr.CdrError:
            self._on_contacts(self._fallback("contacts", data))
            return
        self.contacts[:] = c
        self.have_contacts = True
        self.contacts_ns = _ns(sec, nsec)
        self._release()

    def _on_joints_raw(self, data: bytes) -> None:
        t0 = time.perf_counter()  # the update's time includes reading the message
        try:
            sec, nsec, _mode, names, (pos, vel) = self._js_reader.read(data)
        except cdr.CdrError:
            self._on_joints(self._fallback("joints", data))
            return
        if self.trace is not None:
            self.trace.mark(CTRL_JOINTS, sec * 1_000_000_000 + nsec, t0)
        self._joints(self._Time(sec=sec, nanosec=nsec), names, pos, vel, t0)

    def _on_imu(self, msg) -> None:
        g, a = msg.angular_velocity, msg.linear_acceleration
        self.gyro = np.array((g.x, g.y, g.z))
        self.accel = np.array((a.x, a.y, a.z))
        self.have_imu = True
        self.imu_ns = _ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
        self._release()

    def _on_contacts(self, msg) -> None:
        c = self.contacts
        c[0], c[1], c[2], c[3] = msg.left_toe, msg.left_heel, msg.right_toe, msg.right_heel
        self.have_contacts = True
        self.contacts_ns = _ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
        self._release()

    def _on_joints(self, msg) -> None:
        self._joints(msg.header.stamp, msg.name, msg.position, msg.velocity, time.perf_counter())

    def _joints(self, stamp, names, position, velocity, t0: float) -> None:
        self.joint_gaps.tick()
        if self.p.sync_inputs_by_stamp:
            k = _ns(stamp.sec, stamp.nanosec)
            if self.imu_ns < k or self.contacts_ns < k:
                if self._pending is not None:  # its IMU or foot switches never came: the latest ones
                    self._estimate(*self._pending[1], time.perf_counter())
                self._pending = (k, (stamp, names, position, velocity))
                return
        self._estimate(stamp, names, position, velocity, t0)

    def _release(self) -> None:
        """A held joint state whose stamp's IMU and foot-switch samples are now both in."""
        if self._pending is not None and self.imu_ns >= self._pending[0] and self.contacts_ns >= self._pending[0]:
            held, self._pending = self._pending[1], None
            self._estimate(*held, time.perf_counter())  # the update's time, not the wait

    def _estimate(self, stamp, names, position, velocity, t0: float) -> None:
        if not (self.have_imu and self.have_contacts):
            return
        try:
            q, dq = self._order.take(names, position, velocity)
        except JointOrderError as exc:
            self.rejected_joint_states += 1
            self.log.warning(f"{exc}: ignored", throttle_duration_sec=1.0)
            return
        sample = EstimatorSample(stamp_seconds(stamp), q, dq, self.gyro, self.accel, self.contacts)
        rejected, repeated = self.core.rejected_samples, self.core.repeated_samples
        est = self.core.update(sample)
        if self.core.rejected_samples != rejected:
            self.log.warning("rejected a sample with NaN/inf", throttle_duration_sec=1.0)
            return
        if self.core.repeated_samples != repeated:
            # the robot's time has not moved (a paused sim): the in-process controller gets one estimate per
            # instant (no repeated ticks); subscribers get it again (one that matched late still gets a state)
            if self.on_estimate is None:
                self._publish(est, stamp)
            elif self.on_repeat is not None:
                self.on_repeat()
            return
        self.last_input_time = sample.time
        self.input_wall_time = t0  # when this estimate's input arrived (perf_counter): the tick's start
        self.tick_us.append((time.perf_counter() - t0) * 1e6)
        if self.on_estimate is not None:  # the controller in this process acts before anything is published
            self.on_estimate(est, stamp)
        if self.publish_gate is None or self.publish_gate.due(sample.time):
            self._publish(est, stamp)

    def _publish(self, est, stamp) -> None:
        m = self.msg
        m.header.stamp = stamp
        state_to_msg(est, m)
        self.pub_state.publish(m)
        self.count += 1
        if self.count % self.p.odom_decimation == 0:
            od = self.odom
            od.header.stamp = stamp
            od.pose.pose = m.base_pose
            rot = est.base_rot  # REP-105: twist in the child (base) frame
            v_b, w_b = rot.T.dot(est.base_linvel), rot.T.dot(est.base_angvel)
            od.twist.twist.linear.x, od.twist.twist.linear.y, od.twist.twist.linear.z = v_b.tolist()
            od.twist.twist.angular.x, od.twist.twist.angular.y, od.twist.twist.angular.z = w_b.tolist()
            self.pub_odom.publish(od)

    def _check_stale(self) -> None:
        if self.last_input_time is None:
            return
        if not self.input_watch.stale(self.node.get_clock().now().nanoseconds * 1e-9 - self.last_input_time):
            return
        st = self.core.state
        if st.valid or not st.reason.startswith("inputs stale"):
            self.core.invalidate(f"inputs stale for more than {self.p.input_timeout_s:.3f} s")
            self.log.warning(st.reason)
        self._publish(st, self.msg.header.stamp)

    def _publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        st = self.core.state
        d = DiagnosticStatus(name="bruce_estimator: state", hardware_id="estimator")
        d.level = DiagnosticStatus.OK if st.valid else DiagnosticStatus.ERROR
        d.message = "valid" if st.valid else st.reason
        p50, p99 = self.tick_us.percentiles(50, 99)
        d.values = [KeyValue(key=k, value=v) for k, v in {
            "estimates": str(self.count), "rejected_samples": str(self.core.rejected_samples),
            "rejected_joint_states": str(self.rejected_joint_states),
            "update_us_p50": f"{p50:.1f}", "update_us_p99": f"{p99:.1f}",
            "left_contact": str(st.contact["l"]), "right_contact": str(st.contact["r"]),
            "joint_state_gap_ms_max": f"{1e3 * self.joint_gaps.take():.1f}"}.items()]  # received, since the last report
        arr = self.DiagnosticArray(status=[d])
        arr.header.stamp = ros_runtime.wall_stamp()
        self.pub_diag.publish(arr)


def main(argv=None) -> int:
    return ros_runtime.node_main(EstimatorNode, NODE_NAME, argv, ESTIMATOR_PARAMS)


if __name__ == "__main__":
    raise SystemExit(main())
