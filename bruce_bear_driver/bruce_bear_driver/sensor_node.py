"""bruce-sensor-board: the IMU and foot switches from the sensing microcontroller (USB serial).

Reads the framed binary format of `fake_bus.sensor_frame` (documented there and in the
README) and publishes /imu (sensor_msgs/Imu, gyro + accelerometer, no orientation) and
/foot_contacts. Any other driver publishing sensor_msgs/Imu on /imu can replace the IMU part.
"""

from __future__ import annotations

import threading
import time

from bruce_description import ros_runtime
from bruce_description.params import declare_and_load
from bruce_description.ros_runtime import reliable_qos

from .config import SENSOR_NODE_NAME, SENSOR_PARAMS
from .fake_bus import SensorFrameParser


class SensorBoardNode:
    def __init__(self, node=None):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from sensor_msgs.msg import Imu

        from bruce_msgs.msg import FootContacts

        self.node = n = node or Node(SENSOR_NODE_NAME)
        self.p = p = declare_and_load(n, SENSOR_PARAMS)
        from .node import open_port

        self.port = open_port(p["port"], p["baud"], p["read_timeout_s"], p["port_wait_s"])
        self.parser = SensorFrameParser()
        self.pub_imu = n.create_publisher(Imu, "imu", reliable_qos())
        self.pub_contacts = n.create_publisher(FootContacts, "foot_contacts", reliable_qos())
        self.pub_diag = n.create_publisher(DiagnosticArray, "/diagnostics", reliable_qos(10))
        self.msg_imu = Imu()
        self.msg_imu.header.frame_id = p["frame_id"]
        self.msg_imu.orientation_covariance[0] = -1.0
        g, a = p["gyro_std"] ** 2, p["accel_std"] ** 2
        self.msg_imu.angular_velocity_covariance = [g, 0.0, 0.0, 0.0, g, 0.0, 0.0, 0.0, g]
        self.msg_imu.linear_acceleration_covariance = [a, 0.0, 0.0, 0.0, a, 0.0, 0.0, 0.0, a]
        self.msg_contacts = FootContacts()
        self.frames = 0
        self.last_frame = None
        self.DiagnosticArray = DiagnosticArray
        n.create_timer(1.0, self._diagnostics)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._read_loop, name="sensor-board", daemon=True)
        self.thread.start()

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            data = self.port.read(max(1, self.port.in_waiting))
            if not data:
                continue
            for _seq, _t_us, gyro, accel, contacts in self.parser.feed(data):
                stamp = self.node.get_clock().now().to_msg()
                m = self.msg_imu
                m.header.stamp = stamp
                m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = (float(v) for v in gyro)
                m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = (float(v) for v in accel)
                c = self.msg_contacts
                c.header.stamp = stamp
                c.left_toe, c.left_heel, c.right_toe, c.right_heel = (bool(v) for v in contacts)
                self.pub_imu.publish(m)
                self.pub_contacts.publish(c)
                self.frames += 1
                self.last_frame = time.monotonic()

    def _diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        stale = self.last_frame is None or time.monotonic() - self.last_frame > self.p["stale_timeout_s"]
        arr = self.DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        values = {"frames": self.frames, "bad_checksum": self.parser.bad_checksum,
                  "dropped_frames": self.parser.dropped_seq}
        arr.status = [DiagnosticStatus(level=DiagnosticStatus.ERROR if stale else DiagnosticStatus.OK,
                                       name=f"{SENSOR_NODE_NAME}", message="stale" if stale else "ok",
                                       values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])]
        self.pub_diag.publish(arr)

    def destroy(self) -> None:
        self._stop.set()
        self.thread.join(timeout=1.0)
        self.port.close()


def main(argv=None) -> int:
    return ros_runtime.node_main(SensorBoardNode, SENSOR_NODE_NAME, argv)


if __name__ == "__main__":
    raise SystemExit(main())
