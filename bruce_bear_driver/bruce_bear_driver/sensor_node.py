"""bruce-sensor-board: the IMU and foot switches from the sensing microcontroller (USB serial).

Reads the framed binary format of `sensor_board` (documented there and in the README) and
publishes, at `publish_rate_hz`, /imu (sensor_msgs/Imu: the mean gyro and accelerometer of
the frames since the last message, no orientation) and /foot_contacts (the newest switches).
Any other driver publishing sensor_msgs/Imu on /imu can replace the IMU part.

Shutdown (`ros_runtime.node_main`): `on_shutdown` stops and joins the reading thread while
the node exists, so nothing is published into a destroyed node; `destroy` closes the port.
"""

from __future__ import annotations

import time

from bruce_common import ros_runtime
from bruce_common.params import declare_and_load
from bruce_common.ros_runtime import reliable_qos

from .config import SENSOR_NODE_NAME, SENSOR_PARAMS
from .sensor_board import SensorReader

DIAGNOSTICS_PERIOD_S = 1.0


class SensorBoardNode:
    def __init__(self, node=None):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from sensor_msgs.msg import Imu

        from bruce_msgs.msg import FootContacts

        from .node import open_port

        self.node = n = node or Node(SENSOR_NODE_NAME)
        self.log = n.get_logger()
        self.p = p = declare_and_load(n, SENSOR_PARAMS)
        self.port = open_port(p.port, p.baud, p.read_timeout_s, p.port_wait_s)
        # sensor streams from a hardware loop: best effort, so that a slow reader never blocks the board's loop
        self.pub_imu = n.create_publisher(Imu, "imu", ros_runtime.sensor_qos())
        self.pub_contacts = n.create_publisher(FootContacts, "foot_contacts", ros_runtime.sensor_qos())
        self.pub_diag = n.create_publisher(DiagnosticArray, "/diagnostics", reliable_qos(10))
        self.msg_imu = Imu()
        self.msg_imu.header.frame_id = p.frame_id
        self.msg_imu.orientation_covariance[0] = -1.0
        g, a = p.gyro_std ** 2, p.accel_std ** 2
        self.msg_imu.angular_velocity_covariance = [g, 0.0, 0.0, 0.0, g, 0.0, 0.0, 0.0, g]
        self.msg_imu.linear_acceleration_covariance = [a, 0.0, 0.0, 0.0, a, 0.0, 0.0, 0.0, a]
        self.msg_contacts = FootContacts()
        self.DiagnosticArray = DiagnosticArray
        n.create_timer(DIAGNOSTICS_PERIOD_S, self._diagnostics)
        self.reader = SensorReader(self.port, p.publish_rate_hz, self._publish, log_error=self.log.error).start()
        self._closed = False

    def _publish(self, msg) -> None:
        stamp = self.node.get_clock().now().to_msg()
        m = self.msg_imu
        m.header.stamp = stamp
        m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = (float(v) for v in msg.gyro)
        m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = (float(v) for v in msg.accel)
        c = self.msg_contacts
        c.header.stamp = stamp
        c.left_toe, c.left_heel, c.right_toe, c.right_heel = (bool(v) for v in msg.contacts)
        self.pub_imu.publish(m)
        self.pub_contacts.publish(c)

    def _diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        r = self.reader
        stale = r.last_frame is None or time.monotonic() - r.last_frame > self.p.stale_timeout_s
        arr = self.DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        values = {"frames": r.frames, "published": r.published, "bad_checksum": r.parser.bad_checksum,
                  "dropped_frames": r.parser.dropped_seq, "thread": "running" if r.thread.is_alive() else
                  f"stopped{': ' + r.error if r.error else ''}"}
        arr.status = [DiagnosticStatus(level=DiagnosticStatus.ERROR if stale else DiagnosticStatus.OK,
                                       name=f"{SENSOR_NODE_NAME}", message="stale" if stale else "ok",
                                       values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])]
        self.pub_diag.publish(arr)

    def on_shutdown(self) -> None:
        """While the node exists: stop and join the reading thread (it publishes)."""
        if not self.reader.stop(self.p.shutdown_timeout_s):
            self.log.error(f"the sensing-board thread did not stop within {self.p.shutdown_timeout_s} s")

    def destroy(self) -> None:
        if self._closed:
            return
        self.reader.stop(self.p.shutdown_timeout_s)
        self.port.close()
        self._closed = True


def main(argv=None) -> int:
    return ros_runtime.node_main(SensorBoardNode, SENSOR_NODE_NAME, argv, SENSOR_PARAMS)


if __name__ == "__main__":
    raise SystemExit(main())
