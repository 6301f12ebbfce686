"""bruce_estimator as a process on the sim's topics: valid estimates at the input rate; stale (on the robot's
time) -> invalid."""

import subprocess
import sys

import pytest

from .conftest import PARAMS, spin_until

pytestmark = pytest.mark.ros


def test_estimator_node_tracks_the_sim_and_flags_stale_inputs(rclpy_node, node_process):
    from bruce_description.ros_runtime import reliable_qos as _qos
    from bruce_msgs.msg import RobotState

    states = []
    rclpy_node.create_subscription(RobotState, "robot_state", states.append, _qos())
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
    n = len(states)
    spin_until(rclpy_node, lambda: False, 0.5)
    assert all(s.valid for s in states[n:])
    # ...when it moves on without joint input, the estimate goes invalid within input_timeout_s of it.
    from rosgraph_msgs.msg import Clock

    from bruce_description.rosenv import to_ros_time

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
