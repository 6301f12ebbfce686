"""The driver on the fake hardware: the controllers' cores standing the MuJoCo robot through
the fake BEAR chain (real pty bytes), and the driver + sensing-board nodes as processes."""

import time
from pathlib import Path

import pytest

from bruce_bear_driver.fake_bus import Faults

from .conftest import spin_until

PARAMS = Path(__file__).resolve().parents[1] / "params"


def test_stack_stands_10_s_on_the_fake_bus_with_1_percent_corrupted_replies():
    from bruce_bringup.fake_hw import attach
    from bruce_bringup.inproc import InprocRunner

    runner = InprocRunner()
    loop = attach(runner, Faults(corrupt_rate=0.01))
    try:
        log = runner.run_until(10.0)
        assert not log.fell
        assert max(log.tilt) < 5.0
        assert min(b[2] for b in log.base) > 0.38
        assert loop.driver.state == "RUNNING", loop.driver.reason
        assert loop.bus.stats.bad_checksum > 500  # the corruption happened (~1 % of 100k replies)...
        assert loop.driver.stats.failed_cycles < 0.01 * loop.driver.stats.cycles  # ...and was survived
    finally:
        loop.close()


@pytest.mark.ros
def test_driver_and_sensor_nodes_on_the_fake_robot(rclpy_node, node_process, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Imu, JointState

    from bruce_description import model as desc
    from bruce_description.ros_runtime import reliable_qos
    from bruce_msgs.msg import FootContacts, JointCommand

    node = rclpy_node
    import subprocess
    import sys

    fake = subprocess.Popen([sys.executable, "-m", "bruce_bear_driver.fake_robot", "--link-dir", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        t_end = time.monotonic() + 30.0
        while not (tmp_path / "sensors").exists() and time.monotonic() < t_end:
            time.sleep(0.05)
        assert (tmp_path / "sensors").exists(), "the fake robot did not start"
        js, imu, contacts, diag = [], [], [], []
        node.create_subscription(JointState, "joint_states", lambda m: js.append(time.monotonic()), reliable_qos())
        node.create_subscription(Imu, "imu", imu.append, reliable_qos())
        node.create_subscription(FootContacts, "foot_contacts", contacts.append, reliable_qos())
        node.create_subscription(DiagnosticArray, "/diagnostics", diag.append, reliable_qos(10))
        driver = node_process("bruce_bear_driver.node", PARAMS / "bear_driver.yaml", "-p",
                              f"port:={tmp_path / 'bear'}", "-p", "diagnostics_rate_hz:=50.0",
                              # the fake robot shares the 2 cores with four processes: allow it late replies,
                              # and a second of start-up pings (3 x 10 ms was seen to miss it on a loaded machine)
                              "-p", "bus_timeout_s:=0.01", "-p", "ping_attempts:=100")
        node_process("bruce_bear_driver.sensor_node", PARAMS / "sensor_board.yaml", "-p",
                     f"port:={tmp_path / 'sensors'}")

        def bus_state():
            for arr in reversed(diag):
                for st in arr.status:
                    if st.name.endswith(": bus"):
                        return {kv.key: kv.value for kv in st.values}
            return {}

        if not spin_until(node, lambda: len(js) > 50 and imu and contacts, 40.0):
            code, out = driver.stop()  # say why: the driver's own log
            pytest.fail(f"joint_states {len(js)}, imu {len(imu)}; the driver exited {code}: {out[-3000:]}")
        n0, t0 = len(js), time.monotonic()
        spin_until(node, lambda: False, 2.0)
        rate = (len(js) - n0) / (time.monotonic() - t0)
        assert rate > 300.0, rate  # 1 kHz bus; the probe's own spinning limits what it counts
        assert bus_state().get("state") == "STANDBY"
        # a PD hold at the stand pose -> RUNNING; then silence -> DAMPING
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
        assert bus_state().get("state") == "RUNNING", bus_state()
        t_last = time.monotonic()
        assert spin_until(node, lambda: bus_state().get("state") == "DAMPING", 2.0), bus_state()
        assert time.monotonic() - t_last < 0.5
        code, out = driver.stop()
        assert code == 0, out
    finally:
        fake.terminate()
        fake.wait(timeout=10)
