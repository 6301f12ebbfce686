"""bruce-bear-driver: the ten leg BEARs over RS-485 as a ROS 2 node, the sim node's interface.

Subscribes /joint_commands (bruce_msgs/JointCommand, the same the sim takes); publishes
/joint_states at `publish_rate_hz` (the newest reading of the bus, which runs at
`bus_rate_hz` on its own thread) and /diagnostics (driver state, bus counters including
serial write timeouts, cycle time, per-motor temperature, voltage and error bits). Service
driver/arm (std_srvs/Trigger) re-arms after an E-stop or a bus fault.

Shutdown (`ros_runtime.node_main`): `on_shutdown` stops and joins the bus thread and writes
damping while the node still exists; `destroy` (after the node) closes the port. Damping is
written on every exit path (see driver.py for what damping is on the BEAR).
"""

from __future__ import annotations

import threading
import time

import numpy as np

from bruce_common import ros_runtime
from bruce_common.params import declare_and_load
from bruce_common.ros_runtime import reliable_qos
from bruce_common.rosenv import from_ros_time
from bruce_description import model as desc
from bruce_description.joint_command import CommandRejected, parse_command

from .bus_loop import BusLoop
from .config import DRIVER_PARAMS, NODE_NAME
from .driver import READ_REGS, WRITE_REGS, BearDriver
from .protocol import BearBus, bulk_packet, error_text, status_packet, wire_time_s

PORT_POLL_S = 0.1  # how often the port's appearance is checked while waiting for it


def open_port(port: str, baud: int, read_timeout: float, wait_s: float = 0.0, write_timeout: float | None = None):
    """Open the serial device, waiting up to ``wait_s`` for it to appear (USB re-enumeration,
    a fake robot still starting)."""
    import os

    import serial

    t_end = time.monotonic() + wait_s
    while not os.path.exists(port) and time.monotonic() < t_end:
        time.sleep(PORT_POLL_S)
    return serial.Serial(port, baud, timeout=read_timeout, write_timeout=write_timeout)


def wire_floor_bytes(n_motors: int) -> int:
    """Bytes on the wire of one bulk cycle (3 reads, 3 writes) for ``n_motors``."""
    out = len(bulk_packet(list(range(1, n_motors + 1)), READ_REGS, WRITE_REGS, [(0.0, 0.0, 0.0)] * n_motors))
    return out + n_motors * len(status_packet(1, 0x80, bytes(4 * len(READ_REGS))))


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
        self.port = open_port(p.port, p.baud, min(0.0005, p.bus_timeout_s), p.port_wait_s,
                              write_timeout=p.write_timeout_s)
        self.bus = BearBus(self.port, timeout_s=p.bus_timeout_s, retries=p.bus_retries,
                           write_timeout_s=p.write_timeout_s)
        self.driver = BearDriver(self.bus, p)
        self.lock = threading.Lock()
        self.rejected = 0
        self.last_rejection = ""
        try:
            self.driver.startup()
        except Exception:
            self.port.close()
            raise
        versions = sorted({f"{i.get('version', 0):#010x}" for i in self.driver.motor_info.values()})
        self.log.info(f"BEAR bus on {p.port} at {p.baud} baud: {len(self.driver.ids)} motors answer "
                      f"(firmware {', '.join(versions)}), {self.driver.state}")
        # best effort: a reliable writer's publish blocked this bus thread for 74 ms once mid-run (fake-hw)
        self.pub_js = n.create_publisher(JointState, "joint_states", ros_runtime.sensor_qos())
        self.pub_diag = n.create_publisher(DiagnosticArray, "/diagnostics", reliable_qos(10))
        n.create_subscription(JointCommand, "joint_commands", self._on_command, reliable_qos())
        n.create_service(Trigger, "driver/arm", self._on_arm)
        n.create_timer(1.0 / p.diagnostics_rate_hz, self._publish_diagnostics)
        self.msg_js = JointState(name=list(desc.JOINT_NAMES))
        self.DiagnosticArray = DiagnosticArray
        self.wire_floor_us = wire_time_s(wire_floor_bytes(len(self.driver.ids)), p.baud) * 1e6
        self.loop = BusLoop(self.driver, self.lock, p.bus_rate_hz, p.publish_rate_hz, self._publish_js,
                            log_error=self.log.error).start()
        self._closed = False

    def _on_command(self, msg) -> None:
        try:
            cmd = parse_command(msg.mode, msg.name, msg.position, msg.velocity, msg.effort, msg.kp, msg.kd,
                                from_ros_time(msg.header.stamp), self.p.kp_max, self.p.kd_max)
        except CommandRejected as exc:  # the last valid command stays in force (until it goes stale)
            self.rejected += 1
            self.last_rejection = str(exc)
            self.log.warning(f"rejected /joint_commands: {exc}", throttle_duration_sec=1.0)
            return
        with self.lock:
            self.driver.set_command(cmd)

    def _on_arm(self, _req, resp):
        with self.lock:
            resp.success = self.driver.arm()
            resp.message = f"{self.driver.state}: {self.driver.reason}"
        return resp

    def _publish_js(self, reading) -> None:
        m = self.msg_js
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.position, m.velocity, m.effort = reading.q.tolist(), reading.dq.tolist(), reading.tau.tolist()
        self.pub_js.publish(m)

    def diagnostics_values(self) -> dict:
        d, st, bs = self.driver, self.driver.stats, self.bus.stats
        cyc = np.array(st.cycle_us[-1000:]) if st.cycle_us else np.zeros(1)
        return {"state": d.state, "reason": d.reason, "cycles": st.cycles, "failed_cycles": st.failed_cycles,
                "published": self.loop.published, "bus_thread": "running" if self.loop.alive else
                f"stopped{': ' + self.loop.error if self.loop.error else ''}",
                "retries": bs.retries, "timeouts": bs.timeouts, "bad_checksum": bs.bad_checksum,
                "unexpected_replies": bs.unexpected, "stale_replies": bs.stale, "write_timeouts": bs.write_timeouts,
                "write_failures": bs.write_failures, "overruns": self.loop.overruns,
                "cycle_us_p50": f"{np.percentile(cyc, 50):.0f}", "cycle_us_p99": f"{np.percentile(cyc, 99):.0f}",
                "cycle_us_max": f"{cyc.max():.0f}",
                "publish_gap_ms_max": f"{1e3 * self.loop.publish_gaps.take():.1f}",  # since the last report
                **{k: f"{v:.1f}" for k, v in self.loop.take_stalls().items()},
                "clamped_current": st.clamped_current, "clamped_velocity": st.clamped_velocity,
                "limit_events": st.limit_events, "rejected_commands": self.rejected,
                "last_rejection": self.last_rejection, "wire_time_floor_us": f"{self.wire_floor_us:.0f}"}

    def _publish_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        d = self.driver
        arr = self.DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        ok = d.state in ("RUNNING", "STANDBY") and self.loop.alive
        level = DiagnosticStatus.OK if ok else DiagnosticStatus.ERROR
        values = [KeyValue(key=k, value=str(v)) for k, v in self.diagnostics_values().items()]
        status = [DiagnosticStatus(level=level, name=f"{NODE_NAME}: bus", message=f"{d.state}: {d.reason}",
                                   values=values)]
        for mid, info in sorted(d.motor_info.items()):
            err = int(info.get("error", 0x80))
            status.append(DiagnosticStatus(
                level=DiagnosticStatus.OK if err & 0x7F == 0 else DiagnosticStatus.WARN,
                name=f"{NODE_NAME}: motor {mid}", message=error_text(err & 0x7F),
                values=[KeyValue(key=k, value=f"{info[k]:.1f}" if isinstance(info[k], float) else str(info[k]))
                        for k in ("temperature", "powerstage_temperature", "voltage", "error", "torque_enable")
                        if k in info]))
        arr.status = status
        self.pub_diag.publish(arr)

    def on_shutdown(self) -> None:
        """While the node can still publish: stop and join the bus thread, write damping."""
        if not self.loop.stop(self.p.shutdown_timeout_s):
            self.log.error(f"the bus thread did not stop within {self.p.shutdown_timeout_s} s")
        with self.lock:
            try:
                self.driver.shutdown()  # damping on every exit path
            except Exception as exc:  # noqa: BLE001 - a dead port: nothing more can be done
                self.log.error(f"damping at shutdown could not be written: {exc!r}")

    def destroy(self) -> None:
        """After the node is destroyed (or without a node having spun): the thread is stopped,
        damping written (again, harmless), the port closed."""
        if self._closed:
            return
        self.loop.stop(self.p.shutdown_timeout_s)
        with self.lock:
            try:
                self.driver.shutdown()
            except Exception:  # noqa: BLE001, S110 - best effort on the last exit path
                pass
        self.port.close()
        self._closed = True


def main(argv=None) -> int:
    return ros_runtime.node_main(BearDriverNode, NODE_NAME, argv, DRIVER_PARAMS)


if __name__ == "__main__":
    raise SystemExit(main())
