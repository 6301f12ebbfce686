"""Operator tools: teleop key handling and the process; launch profiles; colcon-shaped packages."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from bruce_tools.teleop import Limits, TeleopState

from .conftest import spin_until

ROOT = Path(__file__).resolve().parents[1]


def test_teleop_keys_follow_teleop_twist_keyboard_and_respect_limits():
    st = TeleopState(Limits(vx=0.5, vx_back=0.3, vy=0.2, wz=1.0))
    st.key("i")
    assert st.command() == (0.25, 0.0, 0.0)  # half the limit to start
    st.key("j")
    assert st.command() == (0.0, 0.0, 0.5)
    st.key("J")  # holonomic: strafe left
    assert st.command()[1] == pytest.approx(0.2)  # 0.25 clamped to the lateral limit
    for _ in range(30):
        st.key("q")
    st.key(",")
    assert st.command() == (-0.3, 0.0, 0.0)  # backward limit
    st.key("u")
    assert st.command() == (0.5, 0.0, 1.0)
    st.key("k")
    assert st.command() == (0.0, 0.0, 0.0)
    assert st.key("2") == 2 and st.key("1") == 1 and st.key("0") == 3


def test_gamepad_axes_map_to_limited_commands():
    from bruce_tools.teleop import Gamepad

    pad = Gamepad.__new__(Gamepad)  # no device here: the mapping alone
    pad.lim, pad.deadzone = Limits(vx=0.5, vx_back=0.3, vy=0.2, wz=1.0), 0.1
    pad.ranges = {"ABS_X": (0, 255), "ABS_Y": (0, 255), "ABS_RX": (0, 255)}
    pad.axes = {"ABS_X": pad._norm("ABS_X", 128), "ABS_Y": pad._norm("ABS_Y", 0), "ABS_RX": pad._norm("ABS_RX", 255)}
    vx, vy, wz = pad.command()
    assert vx == pytest.approx(0.5) and vy == 0.0 and wz == pytest.approx(-1.0)  # stick up, centre, right
    pad.axes["ABS_Y"] = pad._norm("ABS_Y", 255)
    assert pad.command()[0] == pytest.approx(-0.3)  # stick down: the backward limit


@pytest.mark.ros
def test_teleop_process_publishes_and_zeroes_on_exit(rclpy_node):
    from geometry_msgs.msg import Twist

    from bruce_common.ros_runtime import reliable_qos

    got = []
    rclpy_node.create_subscription(Twist, "cmd_vel", lambda m: got.append((m.linear.x, m.angular.z)),
                                   reliable_qos(10))
    proc = subprocess.Popen([sys.executable, "-m", "bruce_tools.teleop"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        assert spin_until(rclpy_node, lambda: len(got) > 3, 30.0)
        proc.stdin.write(b"i")
        proc.stdin.flush()
        assert spin_until(rclpy_node, lambda: got[-1] == (0.25, 0.0), 10.0), got[-3:]
        proc.stdin.write(b"\x03")
        proc.stdin.flush()
        proc.wait(timeout=20)
        spin_until(rclpy_node, lambda: got[-1] == (0.0, 0.0), 5.0)
        assert got[-1] == (0.0, 0.0)
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.ros
def test_launch_fake_hw_profile_runs_the_driver_graph(ros_domain, rclpy_node, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray

    from bruce_common.ros_runtime import reliable_qos

    diag = {}

    def on_diag(arr):
        for st in arr.status:
            diag[st.name] = {kv.key: kv.value for kv in st.values} | {"_msg": st.message}

    rclpy_node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, reliable_qos(10))
    # the launcher's output goes to a file: a pipe read only at the end can fill and block the launcher
    log = open(tmp_path / "launch.log", "w")  # noqa: SIM115 - closed in finally
    proc = subprocess.Popen([sys.executable, "-m", "bruce_experiments.cli", "launch", "fake-hw", "--hold",
                             "--fake-dir", str(tmp_path / "fake"), "--duration", "120"],
                            stdout=log, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        def bus():
            return diag.get("bruce_bear_driver: bus", {})

        assert spin_until(rclpy_node, lambda: bus().get("state") == "RUNNING", 90.0), bus()
        assert spin_until(rclpy_node, lambda: "bruce_sensor_board" in diag, 10.0)
        c0 = int(bus().get("cycles", 0))
        assert spin_until(rclpy_node, lambda: int(bus().get("cycles", 0)) > c0 + 500, 10.0), bus()  # it keeps cycling
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=60)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            log.close()
    out = (tmp_path / "launch.log").read_text()
    assert proc.returncode == 0, out[-2000:]
    assert "stopped {" in out and "'bear_driver': 0" in out, out[-2000:]


def test_colcon_build_produces_what_ros2_run_uses(tmp_path):
    """colcon build into a temporary install space: the ament index entry and lib/<pkg>/<exe>
    exist, and an executable runs from there (bruce_msgs comes from the environment)."""
    cmd = ["colcon", "build", "--base-paths", str(ROOT), "--packages-ignore", "bruce_msgs",
           "--packages-select", "bruce_common", "bruce_description", "bruce_sim", "bruce_bear_driver",  # + its deps
           "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install")]
    out = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    inst = tmp_path / "install" / "bruce_bear_driver"
    assert (inst / "share" / "ament_index" / "resource_index" / "packages" / "bruce_bear_driver").exists()
    assert (inst / "share" / "bruce_bear_driver" / "package.xml").exists()
    for exe in ("bruce-bear-driver", "bruce-sensor-board", "bruce-fake-robot"):
        assert os.access(inst / "lib" / "bruce_bear_driver" / exe, os.X_OK), exe
    site = next(inst.glob("lib/python3*/site-packages"))
    env = dict(os.environ, PYTHONPATH=f"{site}:{os.environ.get('PYTHONPATH', '')}")
    run = subprocess.run([str(inst / "lib" / "bruce_bear_driver" / "bruce-fake-robot"), "--help"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and "--link-dir" in run.stdout, run.stderr[-2000:]
    where = subprocess.run([sys.executable, "-c", "import bruce_bear_driver; print(bruce_bear_driver.__file__)"],
                           env=env, capture_output=True, text=True, timeout=60)
    assert str(tmp_path) in where.stdout, where.stdout


@pytest.mark.ros
def test_status_shows_the_live_graph(ros_domain, node_process):
    params = ROOT / "params"
    node_process("bruce_bringup.hold_node", params / "hold.yaml", "-p", "use_sim_time:=true")
    node_process("bruce_sim.node", params / "sim.yaml")  # real time: diagnostics every second
    out = subprocess.run([sys.executable, "-m", "bruce_tools.status", "--once", "8"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "bruce_sim up" in out.stdout
    rates = {line.split()[0]: float(line.split()[1]) for line in out.stdout.splitlines()
             if line.startswith("/joint_states") or line.startswith("/clock")}
    assert rates["/joint_states"] > 10.0 and rates["/clock"] > 10.0, out.stdout
    assert "bruce_sim: actuators" in out.stdout
