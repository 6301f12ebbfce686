"""The driver on the fake hardware: the controllers' cores standing the MuJoCo robot through
the fake BEAR chain (real pty bytes), and the driver + sensing-board nodes as processes."""

import math
import os
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

import numpy as np
import pytest

from bruce_bear_driver import protocol as bp
from bruce_bear_driver.fake_bus import FakeBearChain, Faults, PtyServer, sensor_frame
from bruce_bear_driver.transmission import Transmission

from .conftest import spin_until

PARAMS = Path(__file__).resolve().parents[1] / "params"
FRAME_PERIOD_S = 0.001  # the sensing board's 1 kHz


def test_stack_stands_on_the_fake_bus_with_1_percent_corrupted_replies():
    from bruce_bear_driver.fake_hw import attach
    from bruce_experiments.inproc import InprocRunner

    runner = InprocRunner()
    # the fake answers from a Python thread of this process: a real chain's 2 ms would measure the load
    loop = attach(runner, Faults(corrupt_rate=0.01), driver_overrides={"bus_timeout_s": 0.01})
    try:
        log = runner.run_until(5.0)
        assert not log.fell
        assert max(log.tilt) < 5.0
        assert min(b[2] for b in log.base) > 0.38
        assert loop.driver.state == "RUNNING", loop.driver.reason
        assert loop.bus.stats.bad_checksum > 250  # the corruption happened (~1 % of 50k replies)...
        # ...and was survived: a cycle fails only when both attempts hit one, (1 - 0.99^10)^2 = 0.9 %
        assert loop.driver.stats.failed_cycles < 0.02 * loop.driver.stats.cycles
        assert not any(m.ignored for m in loop.robot.chain.motors.values())  # no goal beyond a limit
    finally:
        loop.close()


def _bus_state(diag):
    for arr in reversed(diag):
        for st in arr.status:
            if st.name.endswith(": bus"):
                return {kv.key: kv.value for kv in st.values}
    return {}


class FakeBoard:
    """The sensing board: constant frames at 1 kHz into a pty (the node opens ``self.port``)."""

    GYRO, ACCEL, CONTACTS = [0.5, -1.0, 2.0], [0.25, 0.0, 9.5], [True, False, False, True]

    def __init__(self):
        self.master, self.slave = os.openpty()
        tty.setraw(self.master)
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.port = os.ttyname(self.slave)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        seq = 0
        while not self._stop.wait(FRAME_PERIOD_S):  # pacing of the frames, not a synchronisation
            seq += 1
            try:
                os.write(self.master, sensor_frame(seq, seq * 1000, self.GYRO, self.ACCEL, self.CONTACTS))
            except (BlockingIOError, OSError):
                pass  # nobody reads yet: the pty is full

    def close(self):
        self._stop.set()
        self.thread.join(timeout=2.0)
        for fd in (self.master, self.slave):
            os.close(fd)


@pytest.mark.ros
def test_driver_and_sensor_nodes_run_reject_bad_commands_and_damp_on_sigint(rclpy_node, node_process):
    """The driver node and the sensing-board node as processes, on the fake chain (a pty served from
    this process) and a fake board: start-up, /joint_states from the bus, commands -> RUNNING, bad
    commands rejected and counted while the last valid one stays in force, and SIGINT: damping
    written (mode 3, torque on, zero goals, no latch), both exit 0 without an exception."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Imu, JointState

    from bruce_common.ros_runtime import reliable_qos, sensor_qos
    from bruce_description import model as desc
    from bruce_msgs.msg import FootContacts, JointCommand

    node = rclpy_node
    chain = FakeBearChain()
    chain.motors[1].stat[bp.Stat.PRESENT_POSITION] = 0.2  # hip yaw = -b1
    server = PtyServer(chain).start()
    board = FakeBoard()
    board.thread.start()
    try:
        js, imu, contacts, diag = [], [], [], []
        node.create_subscription(JointState, "joint_states", js.append, sensor_qos(100))  # hardware: best effort
        node.create_subscription(Imu, "imu", imu.append, sensor_qos(100))
        node.create_subscription(FootContacts, "foot_contacts", contacts.append, sensor_qos(100))
        node.create_subscription(DiagnosticArray, "/diagnostics", diag.append, reliable_qos(10))
        driver = node_process("bruce_bear_driver.node", PARAMS / "bear_driver.yaml", "-p", f"port:={server.port}",
                              "-p", "diagnostics_rate_hz:=20.0", "-p", "command_timeout_s:=3.0",
                              # the fake answers from this (loaded) test process: allow it late replies
                              "-p", "bus_timeout_s:=0.01", "-p", "ping_attempts:=100")
        sensor = node_process("bruce_bear_driver.sensor_node", PARAMS / "sensor_board.yaml", "-p",
                              f"port:={board.port}")
        if not spin_until(node, lambda: len(js) > 20 and imu and contacts and _bus_state(diag), 40.0):
            code, out = driver.stop()
            pytest.fail(f"joint_states {len(js)}, imu {len(imu)}; the driver exited {code}: {out[-3000:]}")
        assert _bus_state(diag)["state"] == "STANDBY"
        assert js[-1].position[0] == pytest.approx(-0.2, abs=1e-6)
        m = imu[-1]
        assert [m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z] == pytest.approx(FakeBoard.GYRO)
        assert [m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z] == pytest.approx(
            FakeBoard.ACCEL)
        c = contacts[-1]
        assert [c.left_toe, c.left_heel, c.right_toe, c.right_heel] == FakeBoard.CONTACTS

        # a valid command: feed-forward only, so the goal_iq it gives is known exactly
        tau = np.linspace(-1.0, 1.0, 10)
        iq = Transmission().motor_torque(tau) / 0.35
        pub = node.create_publisher(JointCommand, "joint_commands", reliable_qos())
        cmd = JointCommand(mode=JointCommand.MODE_DIRECT_FORCE, name=list(desc.JOINT_NAMES))
        cmd.position, cmd.velocity, cmd.effort = [0.0] * 10, [0.0] * 10, tau.tolist()
        cmd.kp, cmd.kd = [0.0] * 10, [0.0] * 10

        def commanded():
            return (np.all(chain.registers(bp.Stat.TORQUE_ENABLE) == bp.TORQUE_ENABLED)
                    and np.allclose(chain.registers(bp.Stat.GOAL_IQ), iq, atol=1e-5))

        t_end = time.monotonic() + 20.0
        while not commanded() and time.monotonic() < t_end:
            cmd.header.stamp = node.get_clock().now().to_msg()
            pub.publish(cmd)
            spin_until(node, lambda: False, 0.005)
        assert commanded(), _bus_state(diag)
        t_valid = time.monotonic()
        # bad commands only: rejected, counted; the last valid one stays in force
        bad_names = JointCommand(mode=JointCommand.MODE_DIRECT_FORCE, name=["knee"] * 10)
        bad_names.position = bad_names.velocity = bad_names.effort = bad_names.kp = bad_names.kd = [0.0] * 10
        bad_nan = JointCommand(mode=JointCommand.MODE_DIRECT_FORCE, name=list(desc.JOINT_NAMES))
        bad_nan.position, bad_nan.velocity, bad_nan.kp, bad_nan.kd = [0.0] * 10, [0.0] * 10, [0.0] * 10, [0.0] * 10
        bad_nan.effort = [float("nan")] * 10
        n_bad, t_bad = 0, time.monotonic()
        t_end = time.monotonic() + 10.0
        while int(_bus_state(diag).get("rejected_commands", 0)) < 4 and time.monotonic() < t_end:
            pub.publish(bad_names if n_bad % 2 else bad_nan)
            n_bad += 1
            spin_until(node, lambda: False, 0.01)
        st = _bus_state(diag)
        assert int(st["rejected_commands"]) >= 4, st
        assert time.monotonic() - t_valid < 3.0, "too slow to tell: the valid command went stale"
        assert st["state"] == "RUNNING" and commanded(), st
        assert {"write_timeouts", "write_failures", "stale_replies", "published"} <= set(st)  # the counters

        bad_s = time.monotonic() - t_bad
        code, out = driver.stop()
        assert code == 0, out[-3000:]
        assert "Traceback" not in out and "Exception" not in out, out[-3000:]
        # the rejections are logged, throttled to one line a second (not one per bad command)
        warned = out.count("rejected /joint_commands")
        assert 1 <= warned <= math.ceil(bad_s) + 1 and (n_bad <= 2 or warned < n_bad), (warned, n_bad, bad_s)
        for mid, mot in chain.motors.items():  # damping on SIGINT: the motors damp on their own now
            assert mot.stat[bp.Stat.TORQUE_ENABLE] == bp.TORQUE_ENABLED and not mot.latched, mid
            assert mot.stat[bp.Stat.GOAL_IQ] == 0.0 and mot.stat[bp.Stat.GOAL_VELOCITY] == 0.0, mid
        code, out = sensor.stop()
        assert code == 0, out[-3000:]
        assert "InvalidHandle" not in out and "Traceback" not in out, out[-3000:]
    finally:
        server.close()
        board.close()


@pytest.mark.slow
@pytest.mark.ros
def test_driver_and_sensor_nodes_on_the_fake_robot(rclpy_node, node_process, tmp_path):
    """The same nodes on bruce-fake-robot (the MuJoCo robot behind the fake chain, its own process):
    STANDBY -> RUNNING on a PD hold -> DAMPING when the commands stop."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Imu, JointState

    from bruce_common.ros_runtime import reliable_qos, sensor_qos
    from bruce_description import model as desc
    from bruce_msgs.msg import FootContacts, JointCommand

    node = rclpy_node
    fake = subprocess.Popen([sys.executable, "-m", "bruce_bear_driver.fake_robot", "--link-dir", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert spin_until(node, lambda: (tmp_path / "sensors").exists(), 30.0), "the fake robot did not start"
        js, imu, contacts, diag = [], [], [], []
        node.create_subscription(JointState, "joint_states", lambda m: js.append(time.monotonic()), sensor_qos(100))
        node.create_subscription(Imu, "imu", imu.append, sensor_qos(100))
        node.create_subscription(FootContacts, "foot_contacts", contacts.append, sensor_qos(100))
        node.create_subscription(DiagnosticArray, "/diagnostics", diag.append, reliable_qos(10))
        driver = node_process("bruce_bear_driver.node", PARAMS / "bear_driver.yaml", "-p",
                              f"port:={tmp_path / 'bear'}", "-p", "diagnostics_rate_hz:=50.0",
                              "-p", "bus_timeout_s:=0.01", "-p", "ping_attempts:=100")
        node_process("bruce_bear_driver.sensor_node", PARAMS / "sensor_board.yaml", "-p",
                     f"port:={tmp_path / 'sensors'}")
        if not spin_until(node, lambda: len(js) > 50 and imu and contacts, 40.0):
            code, out = driver.stop()
            pytest.fail(f"joint_states {len(js)}, imu {len(imu)}; the driver exited {code}: {out[-3000:]}")
        assert _bus_state(diag).get("state") == "STANDBY"
        pub = node.create_publisher(JointCommand, "joint_commands", reliable_qos())
        cmd = JointCommand(mode=JointCommand.MODE_DIRECT_FORCE, name=list(desc.JOINT_NAMES))
        cmd.position = desc.default_model().stand_joint_positions.tolist()
        cmd.velocity, cmd.effort = [0.0] * 10, [0.0] * 10
        cmd.kp, cmd.kd = [20.0] * 10, [1.0] * 10
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            cmd.header.stamp = node.get_clock().now().to_msg()
            pub.publish(cmd)
            spin_until(node, lambda: False, 0.004)
        assert _bus_state(diag).get("state") == "RUNNING", _bus_state(diag)
        assert spin_until(node, lambda: _bus_state(diag).get("state") == "DAMPING", 2.0), _bus_state(diag)
        code, out = driver.stop()
        assert code == 0, out
    finally:
        fake.terminate()
        fake.wait(timeout=10)
