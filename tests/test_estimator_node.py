"""bruce_estimator as a process on the sim's topics: valid estimates at the input rate; stale (on the robot's
time) -> invalid."""

import subprocess
import sys

import pytest

from .conftest import PARAMS, spin_until

pytestmark = pytest.mark.ros


def test_estimator_node_tracks_the_sim_and_flags_stale_inputs(rclpy_node, node_process):
    from diagnostic_msgs.msg import DiagnosticArray

    from bruce_common.ros_runtime import reliable_qos as _qos
    from bruce_msgs.msg import RobotState

    states, diags = [], []
    rclpy_node.create_subscription(RobotState, "robot_state", states.append, _qos())
    rclpy_node.create_subscription(DiagnosticArray, "/diagnostics", lambda a: diags.extend(
        st for st in a.status if st.name == "bruce_estimator: state"), _qos(10))
    node_process("bruce_estimator.node", PARAMS / "estimator.yaml", "-p", "use_sim_time:=true")
    node_process("bruce_bringup.hold_node", PARAMS / "hold.yaml", "-p", "use_sim_time:=true")
    sim = node_process("bruce_sim.node", PARAMS / "sim.yaml", "-p", "time_mode:=lockstep")
    assert spin_until(rclpy_node, lambda: sum(s.valid for s in states) > 300, 60.0), len(states)
    last = [s for s in states if s.valid][-1]
    assert 0.30 < last.dcm.z < 0.40  # CoM height above the stance feet
    assert last.omega == pytest.approx((9.81 / last.dcm.z) ** 0.5)
    assert last.left_contact and last.right_contact
    assert abs(last.base_pose.position.z - 0.42) < 0.02
    assert abs(last.base_twist.linear.x) < 0.05
    # one estimate per joint-state sample (while the sim waits for its first command it
    # repeats t = 0, so only the samples after that are distinct)
    stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in states if s.valid]
    moving = [t for t in stamps if t > 0]
    assert len(moving) > 100 and len(set(moving)) == len(moving)
    code, out = sim.stop()
    assert code == 0, out
    # The robot's time is /clock: while it stands still (the sim stopped, or paused) nothing is stale...
    # (two of the estimator's 1 Hz wall-clock diagnostics after the stop: its 50 Hz stale check ran meanwhile)
    n, n_diag = len(states), len(diags)
    assert spin_until(rclpy_node, lambda: len(diags) >= n_diag + 2, 10.0)
    assert all(d.message == "valid" for d in diags[n_diag:]), [d.message for d in diags[n_diag:]]
    assert all(s.valid for s in states[n:])
    # ...when it moves on without joint input, the estimate goes invalid within input_timeout_s of it.
    from rosgraph_msgs.msg import Clock

    from bruce_common.rosenv import to_ros_time

    clock = rclpy_node.create_publisher(Clock, "/clock", _qos(10))
    t_last = stamps[-1]
    ticks = iter(range(1, 1000))

    def advance():
        clock.publish(Clock(clock=to_ros_time(t_last + 0.01 * next(ticks))))  # 10 ms of robot time a call
        return bool(states) and not states[-1].valid

    assert spin_until(rclpy_node, advance, 10.0)
    assert "stale" in states[-1].reason


def test_estimator_bad_parameter_is_a_startup_error(ros_domain):
    out = subprocess.run([sys.executable, "-m", "bruce_estimator.node", "--ros-args", "--params-file",
                          str(PARAMS / "estimator.yaml"), "-p", "orientation_gain:=-1.0"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "bruce_estimator.orientation_gain" in out.stderr


def test_the_sim_profile_pairs_a_joint_state_with_the_imu_and_switches_of_its_stamp(ros_domain):
    """sync_inputs_by_stamp: a joint state that DDS delivers before its tick's IMU or foot switches is held until
    they are in (else the estimate takes the previous IMU sample, and a lockstep run depends on delivery order),
    or until the next joint state; without it (the hardware) the latest samples, at once."""
    import rclpy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu, JointState

    from bruce_description import model as desc
    from bruce_estimator.node import EstimatorNode
    from bruce_msgs.msg import FootContacts

    def stamped(msg, k):
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0, k * 1_000_000
        return serialize_message(msg)

    def imu(k):
        m = Imu()
        m.angular_velocity.x = float(k)  # the sample's stamp, readable in the estimate's input
        m.linear_acceleration.z = 9.81
        return stamped(m, k)

    def contacts(k):
        m = FootContacts()
        m.left_toe = m.left_heel = m.right_toe = m.right_heel = True
        return stamped(m, k)

    def joints(k):
        m = JointState()
        m.name = list(desc.JOINT_NAMES)
        m.position = desc.default_model().stand_joint_positions.tolist()
        m.velocity = [0.0] * desc.N_JOINTS
        return stamped(m, k)

    rclpy.init(args=["--ros-args", "-p", "sync_inputs_by_stamp:=true"])  # the default context: the node's
    try:
        est = EstimatorNode()
        assert est.p["sync_inputs_by_stamp"] is True
        used = []  # (stamp [ms], the gyro x of the IMU sample the estimate was made with)
        update = est.core.update
        est.core.update = lambda s: (used.append((round(s.time * 1e3), s.gyro[0])), update(s))[1]
        est._on_imu_raw(imu(1)), est._on_contacts_raw(contacts(1)), est._on_joints_raw(joints(1))
        assert used == [(1, 1.0)]
        est._on_joints_raw(joints(2))  # before its IMU and foot switches
        est._on_imu_raw(imu(2))
        assert used == [(1, 1.0)]  # still waits for the foot switches of t = 2 ms
        est._on_contacts_raw(contacts(2))
        assert used == [(1, 1.0), (2, 2.0)]
        est._on_joints_raw(joints(3))  # its IMU never comes: estimated with the latest at the next joint state
        est._on_joints_raw(joints(4))
        assert used[-1] == (3, 2.0) and len(used) == 3
        est._on_imu_raw(imu(4)), est._on_contacts_raw(contacts(4))
        assert used[-1] == (4, 4.0)
        est.p = est.p.replace(sync_inputs_by_stamp=False)  # the hardware's setting: at once, with the latest samples
        est._on_joints_raw(joints(5))
        assert used[-1] == (5, 4.0)
        est.node.destroy_node()
    finally:
        rclpy.shutdown()


def test_a_joint_state_without_a_value_per_joint_is_rejected_and_counted(ros_domain):
    """The names complete but five positions: refused (it raised IndexError in the callback, which ends the node),
    counted and reported; the next good sample is estimated."""
    import rclpy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu, JointState

    from bruce_description import model as desc
    from bruce_estimator.node import EstimatorNode
    from bruce_msgs.msg import FootContacts

    rclpy.init()
    est = EstimatorNode()
    try:
        n = desc.N_JOINTS
        for k, positions in enumerate(([0.0] * 5, list(desc.default_model().stand_joint_positions))):
            imu, fc = Imu(), FootContacts(left_toe=True, left_heel=True, right_toe=True, right_heel=True)
            imu.linear_acceleration.z = 9.81
            js = JointState(name=list(desc.JOINT_NAMES), position=positions, velocity=[0.0] * n)
            for m in (imu, fc, js):
                m.header.stamp.sec = k + 1
            est._on_imu_raw(serialize_message(imu))
            est._on_contacts_raw(serialize_message(fc))
            est._on_joints_raw(serialize_message(js))
            assert est.rejected_joint_states == 1
        assert est.core.last_input_time == 2.0  # the good sample reached the estimator
    finally:
        est.node.destroy_node()
        rclpy.shutdown()
