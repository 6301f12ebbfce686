"""bruce_wbc as a process on the sim graph: IDLE -> STANDING, stands, DAMPING on request, FAULT on a dead estimator."""

import time

import pytest

from bruce_common.ros_runtime import reliable_qos
from bruce_wbc import modes

from .conftest import PARAMS, spin_until

pytestmark = pytest.mark.ros


def test_wbc_node_stands_the_robot_then_damps_and_faults(rclpy_node, node_process):
    from nav_msgs.msg import Odometry

    from bruce_common.ros_runtime import reliable_qos
    from bruce_msgs.msg import ControllerStatus
    from bruce_msgs.srv import SetMode

    node = rclpy_node
    status, truth = [], []
    node.create_subscription(ControllerStatus, "controller_status", status.append, reliable_qos(10))
    node.create_subscription(Odometry, "sim/ground_truth", truth.append, reliable_qos())
    est = node_process("bruce_estimator.node", PARAMS / "estimator.yaml", "-p", "use_sim_time:=true")
    node_process("bruce_wbc.node", PARAMS / "wbc.yaml", "-p", "use_sim_time:=true")
    # a short lockstep timeout: with the estimator dead the sim's time moves on, one period per timeout
    node_process("bruce_sim.node", PARAMS / "sim.yaml", "-p", "time_mode:=lockstep", "-p", "lockstep_timeout_s:=0.05")

    def sim_time():
        return truth[-1].header.stamp.sec + truth[-1].header.stamp.nanosec * 1e-9 if truth else 0.0

    assert spin_until(node, lambda: status and status[-1].mode == modes.STANDING, 90.0), [s.reason for s in status[-3:]]
    t_stand = sim_time()
    assert spin_until(node, lambda: sim_time() > t_stand + 2.0, 120.0)
    standing = [m.pose.pose.position.z for m in truth if m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 > t_stand]
    assert min(standing) > 0.40
    client = node.create_client(SetMode, "controller/set_mode")
    assert spin_until(node, client.service_is_ready, 20.0)
    fut = client.call_async(SetMode.Request(mode=4))  # FALLEN cannot be requested
    assert spin_until(node, fut.done, 10.0) and not fut.result().success
    fut = client.call_async(SetMode.Request(mode=3))
    assert spin_until(node, fut.done, 10.0) and fut.result().success
    assert spin_until(node, lambda: status[-1].mode == 3, 30.0)  # DAMPING
    # re-arm, then kill the estimator: the WBC's watchdog turns it into FAULT
    fut = client.call_async(SetMode.Request(mode=1))
    assert spin_until(node, fut.done, 10.0)
    assert spin_until(node, lambda: status[-1].mode == modes.STANDING, 30.0)
    est.stop()
    assert spin_until(node, lambda: status[-1].mode == 5, 30.0), status[-1].reason
    assert "stale" in status[-1].reason


def test_wbc_node_sends_damping_as_its_last_command_on_ctrl_c(rclpy_node, node_process):
    """Ordered shutdown: the controller's last /joint_commands is damping (before drivers stop)."""
    from bruce_description import model as desc
    from bruce_msgs.msg import JointCommand, RobotState

    node = rclpy_node
    robot = desc.default_model()
    qpos = robot.stand_qpos
    cmds = []
    node.create_subscription(JointCommand, "joint_commands", lambda m: cmds.append(m.mode), reliable_qos())
    pub = node.create_publisher(RobotState, "robot_state", reliable_qos())
    # this test's feeder is a Python loop that a loaded 2-core CI machine can stall for longer than the
    # 50 ms hardware watchdog (which then, correctly, faults and damps): the watchdog is tested elsewhere
    wbc = node_process("bruce_wbc.node", PARAMS / "wbc.yaml", "-p", "state_timeout_s:=5.0")
    st = RobotState(valid=True, joint_name=list(desc.JOINT_NAMES), q=qpos[7:17].tolist(), dq=[0.0] * 10,
                    left_contact=True, right_contact=True, omega=5.2)
    st.base_pose.position.z = float(qpos[2])
    st.base_pose.orientation.w, st.base_pose.orientation.x = float(qpos[3]), float(qpos[4])
    st.base_pose.orientation.y, st.base_pose.orientation.z = float(qpos[5]), float(qpos[6])
    st.com_position.z = 0.4

    def feed():
        st.header.stamp = node.get_clock().now().to_msg()
        pub.publish(st)
        return len(cmds) > 20 and cmds[-1] == JointCommand.MODE_DIRECT_FORCE

    t_end = time.monotonic() + 60.0
    while not feed() and time.monotonic() < t_end:
        spin_until(node, lambda: False, 0.002)
    assert cmds and cmds[-1] == JointCommand.MODE_DIRECT_FORCE  # controlling (IDLE hold or STANDING)
    code, out = wbc.stop()
    assert code == 0, out
    # the process has exited: its last command is in (or in flight), and it is damping
    assert spin_until(node, lambda: cmds[-1] == JointCommand.MODE_DAMPING, 5.0), cmds[-5:]


TORSO_KP = "        kp: [500.0, 500.0, 200.0]"  # its line in params/wbc.yaml (nested: tasks: torso: kp:)


def _params_dir(tmp_path, torso_kp_line: str):
    """A params directory as `bruce launch --params` takes one: common.yaml and wbc.yaml, one line changed."""
    import shutil

    shutil.copy(PARAMS / "common.yaml", tmp_path / "common.yaml")
    text = (PARAMS / "wbc.yaml").read_text()
    assert text.count(TORSO_KP) == 1
    (tmp_path / "wbc.yaml").write_text(text.replace(TORSO_KP, torso_kp_line))
    return tmp_path


def test_the_launcher_starts_the_wbc_on_the_nested_parameter_file(rclpy_node, tmp_path):
    """Our launcher passes params/wbc.yaml (grouped names nested) to the node process as --params-file: rcl
    flattens it, the node declares tasks.torso.kp with the file's value (read back over its parameter service);
    an unknown nested key stops it at start-up (exit 2) naming the dotted key."""
    from rcl_interfaces.srv import GetParameters

    from bruce_bringup.launcher import Launcher, node_spec

    node = rclpy_node
    (tmp_path / "good").mkdir()
    good = _params_dir(tmp_path / "good", "        kp: [450.0, 460.0, 190.0]")
    with Launcher([node_spec("wbc", "bruce_wbc.node", good)], quiet=True, log_dir=tmp_path / "good_logs") as launch:
        client = node.create_client(GetParameters, "/bruce_wbc/get_parameters")
        assert spin_until(node, client.service_is_ready, 60.0), launch.dead()
        fut = client.call_async(GetParameters.Request(names=["tasks.torso.kp", "tasks.swing.w", "regularisation.qdd"]))
        assert spin_until(node, fut.done, 10.0)
        kp, swing_w, qdd = fut.result().values
        assert list(kp.double_array_value) == [450.0, 460.0, 190.0]
        assert list(swing_w.double_array_value) == [1000.0] * 3 and qdd.double_value == 1e-4
        assert not launch.dead()
    (tmp_path / "bad").mkdir()
    bad = _params_dir(tmp_path / "bad", TORSO_KP + "\n        kpp: [1.0, 1.0, 1.0]")
    with Launcher([node_spec("wbc", "bruce_wbc.node", bad)], quiet=True, log_dir=tmp_path / "bad_logs") as launch:
        assert launch.wait(timeout=60.0) == ["wbc"]
        assert launch.procs["wbc"].returncode == 2
    log = (tmp_path / "bad_logs" / "wbc.log").read_text()
    assert "bruce_wbc.tasks.torso.kpp: unknown parameter" in log and "Traceback" not in log, log
