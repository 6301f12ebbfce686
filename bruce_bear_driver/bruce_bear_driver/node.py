"""bruce-bear-driver: the ten leg BEARs over RS-485 as a ROS 2 node, the sim node's interface.

Subscribes /joint_commands (bruce_msgs/JointCommand, the same the sim takes); publishes
/joint_states at the bus rate and /diagnostics (driver state, bus counters, cycle time,
per-motor temperature, voltage and error bits). Service driver/arm (std_srvs/Trigger)
re-arms after an E-stop or a bus fault. The bus cycle runs on its own thread at
`bus_rate_hz`; damping is written on every exit path.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from bruce_description import model as desc
from bruce_description import ros_runtime
from bruce_description.joint_command import CommandRejected, parse_command
from bruce_description.params import declare_and_load
from bruce_description.ros_runtime import reliable_qos
from bruce_description.rosenv import from_ros_time

from .config import DRIVER_PARAMS, NODE_NAME
from .driver import BearDriver
from .protocol import BearBus, error_text, wire_time_s


def open_port(port: str, baud: int, read_timeout: float, wait_s: float = 0.0):
    """Open the serial device, waiting up to ``wait_s`` for it to appear (USB re-enumeration,
    a fake robot still starting)."""
    import os

    import serial

    t_end = time.monotonic() + wait_s
    while not os.path.exists(port) and time.monotonic() < t_end:
        time.sleep(0.1)
    return serial.Serial(port, baud, timeout=read_timeout, write_timeout=0.01)


class BearDriverNode:
    def __init__(self, node=None):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_srvs.srv import Trigger

        from bruce_msgs.msg import JointCommand

        self.node = n = node or Node(NODE_NAME)
        self.log = n.get_logger()
        self.p = p = declare_and_load(n, DRIVER_PARAMS)
        self.port = open_port(p["port"], p["baud"], min(0.0005, p["bus_timeout_s"]), p["port_wait_s"])
        self.bus = BearBus(self.port, timeout_s=p["bus_timeout_s"], retries=p["bus_retries"])
        self.driver = BearDriver(self.bus, p)
        self.lock = threading.Lock()
        self.rejected = 0
        self.driver.startup()
        self.log.info(f"BEAR bus on {p['port']} at {p['baud']} baud: {len(self.driver.ids)} motors answer, "
                      f"{self.driver.state}")
        self.pub_js = n.create_publisher(JointState, "joint_states", reliable_qos())
        self.pub_diag = n.create_publisher(DiagnosticArray, "/diagnostics", reliable_qos(10))
        n.create_subscription(JointCommand, "joint_commands", self._on_command, reliable_qos())
        n.create_service(Trigger, "driver/arm", self._on_arm)
        n.create_timer(1.0 / p["diagnostics_rate_hz"], self._publish_diagnostics)
        self.msg_js = JointState(name=list(desc.JOINT_NAMES))
        self.DiagnosticArray = DiagnosticArray
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._bus_loop, name="bear-bus", daemon=True)
        self.thread.start()

    def _on_command(self, msg) -> None:
        try:
            cmd = parse_command(msg.mode, msg.name, msg.position, msg.velocity, msg.effort, msg.kp, msg.kd,
                                from_ros_time(msg.header.stamp), 500.0, 20.0)
        except CommandRejected as exc:
            self.rejected += 1
            self.log.warning(f"rejected /joint_commands: {exc}", throttle_duration_sec=1.0)
            return
        with self.lock:
            self.driver.set_command(cmd)

    def _on_arm(self, _req, resp):
        with self.lock:
            resp.success = self.driver.arm()
            resp.message = f"{self.driver.state}: {self.driver.reason}"
        return resp

    def _bus_loop(self) -> None:
        period = 1.0 / self.p["bus_rate_hz"]
        next_t = time.monotonic()
        try:
            while not self._stop.is_set():
                with self.lock:
                    reading = self.driver.cycle()
                if reading is not None:
                    m = self.msg_js
                    m.header.stamp = self.node.get_clock().now().to_msg()
                    m.position, m.velocity, m.effort = reading.q.tolist(), reading.dq.tolist(), reading.tau.tolist()
                    self.pub_js.publish(m)
                next_t += period
                delay = next_t - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                else:
                    next_t = time.monotonic()  # overrun: do not try to catch up
        except Exception as exc:  # noqa: BLE001 - any failure: damping, then report
            self.log.error(f"bus thread failed: {exc!r}; damping")
        finally:
            with self.lock:
                self.driver.shutdown()

    def _publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        d, st, bs = self.driver, self.driver.stats, self.bus.stats
        arr = self.DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        level = {"RUNNING": DiagnosticStatus.OK, "STANDBY": DiagnosticStatus.OK}.get(d.state, DiagnosticStatus.ERROR)
        cyc = np.array(st.cycle_us[-1000:]) if st.cycle_us else np.zeros(1)
        n_out = 9 + 3 + 3 + 13 * len(d.ids)  # bulk packet size for 3 reads/3 writes
        n_in = len(d.ids) * (6 + 12)
        values = {"state": d.state, "reason": d.reason, "cycles": st.cycles, "failed_cycles": st.failed_cycles,
                  "retries": bs.retries, "timeouts": bs.timeouts, "bad_checksum": bs.bad_checksum,
                  "unexpected_replies": bs.unexpected, "cycle_us_p50": f"{np.percentile(cyc, 50):.0f}",
                  "cycle_us_p99": f"{np.percentile(cyc, 99):.0f}", "clamped_current": st.clamped_current,
                  "limit_events": st.limit_events, "rejected_commands": self.rejected,
                  "wire_time_floor_us": f"{wire_time_s(n_out + n_in, self.p['baud']) * 1e6:.0f}"}
        status = [DiagnosticStatus(level=level, name=f"{NODE_NAME}: bus", message=f"{d.state}: {d.reason}",
                                   values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])]
        for mid, info in sorted(d.motor_info.items()):
            err = int(info.get("error", 0x80))
            status.append(DiagnosticStatus(
                level=DiagnosticStatus.OK if err & 0x7F == 0 else DiagnosticStatus.WARN,
                name=f"{NODE_NAME}: motor {mid}", message=error_text(err & 0x7F),
                values=[KeyValue(key=k, value=f"{info[k]:.1f}" if isinstance(info[k], float) else str(info[k]))
                        for k in ("temperature", "voltage", "error", "torque_enable") if k in info]))
        arr.status = status
        self.pub_diag.publish(arr)

    def destroy(self) -> None:
        self._stop.set()
        self.thread.join(timeout=1.0)
        with self.lock:
            self.driver.shutdown()  # damping on every exit path
        self.port.close()


def main(argv=None) -> int:
    return ros_runtime.node_main(BearDriverNode, NODE_NAME, argv)


if __name__ == "__main__":
    raise SystemExit(main())
