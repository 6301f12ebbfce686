"""bruce_planner as a process: plans only in WALKING, at its rate; bad /cmd_vel; stale state."""

import math

import numpy as np
import pytest

from bruce_description import model as desc

from .conftest import PARAMS, spin_until

pytestmark = pytest.mark.ros


def test_planner_node_plans_only_when_walking_and_stops_on_stale_state(rclpy_node, node_process):
    from geometry_msgs.msg import Twist
    from rclpy.time import Time

    from bruce_common.ros_runtime import reliable_qos as _qos
    from bruce_msgs.msg import ControllerStatus, FootstepPlan, RobotState

    node = rclpy_node
    plans, status = [], []
    node.create_subscription(FootstepPlan, "footstep_plan", plans.append, _qos())
    node.create_subscription(ControllerStatus, "planner/status", status.append, _qos(10))
    pub_state = node.create_publisher(RobotState, "robot_state", _qos())
    pub_ctrl = node.create_publisher(ControllerStatus, "controller_status", _qos(10))
    pub_cmd = node.create_publisher(Twist, "cmd_vel", _qos(10))
    node_process("bruce_planner.node", PARAMS / "planner.yaml")
    robot = desc.default_model()
    msg = RobotState(valid=True, joint_name=list(desc.JOINT_NAMES), q=robot.stand_joint_positions.tolist(),
                     dq=[0.0] * 10, left_contact=True, right_contact=True, omega=math.sqrt(9.81 / 0.37))
    msg.base_pose.position.z = float(robot.stand_qpos[2])
    msg.base_pose.orientation.w = 1.0
    msg.dcm.x, msg.dcm.y, msg.dcm.z = 0.05, 0.002, 0.37
    feeding = {"on": True, "walking": False}
    sent = {"due": [0], "early": []}  # the stamps [ns] of the states sent in pairs
    pair_ns, early_ns = 5_000_000, 1_000_000

    def feed():
        # Two states per feed, 1 ms of the robot's time apart: the first at least 5 ms after the previous pair's
        # (more than the replan period, 2 ms at 500 Hz), the second less than a period after it, so the planner
        # plans on the first of each pair only, however late the timer fires.
        if feeding["on"]:
            t_due = max(node.get_clock().now().nanoseconds, sent["due"][-1] + pair_ns)
            for key, t in (("due", t_due), ("early", t_due + early_ns)):
                msg.header.stamp = Time(nanoseconds=t).to_msg()
                pub_state.publish(msg)
                sent[key].append(t)
        ctrl = ControllerStatus(mode=2 if feeding["walking"] else 1)
        pub_ctrl.publish(ctrl)

    timer = node.create_timer(0.005, feed)
    # A stray /cmd_vel while standing does not make it walk.
    pub_cmd.publish(Twist())
    assert spin_until(node, lambda: any("standing" in s.reason for s in status), 30.0)
    assert not plans
    # WALKING: plans at the replan rate with N footholds.
    feeding["walking"] = True
    bad = Twist()
    bad.linear.x = math.nan
    pub_cmd.publish(bad)
    assert spin_until(node, lambda: len(plans) > 200, 30.0)
    last = plans[-1]
    assert len(last.footholds) == 3 and 0.18 - 1e-9 <= last.step_duration <= 0.30 + 1e-9
    # The replan rate is one of the robot's time, whatever the load: each plan is stamped with the state it was
    # planned on, and never on a state less than a replan period after the last plan's (the planner keeps only the
    # newest state, so a state that a busy machine delivers late may be skipped: then its pair's second one is due)
    planned = [p.header.stamp.sec * 1_000_000_000 + p.header.stamp.nanosec for p in plans]
    from bruce_common.params import load_node_params
    from bruce_planner.config import NODE_NAME, PLANNER_PARAMS

    period_ns = 1e9 / load_node_params(NODE_NAME, PLANNER_PARAMS, PARAMS / "planner.yaml")["replan_rate_hz"]
    assert set(planned) <= set(sent["due"]) | set(sent["early"])
    gaps = np.diff(planned)
    assert gaps.min() >= period_ns - 1e3, gaps.min()  # never faster than the replan rate
    in_window = [t for t in sent["due"] if min(planned) <= t <= max(planned)]
    assert len(planned) >= 0.5 * len(in_window), (len(planned), len(in_window))  # and not much slower than the feed
    # /diagnostics reports what /cmd_vel did (issue 15.8): the NaN rejected, a 100 m/s command clamped
    from diagnostic_msgs.msg import DiagnosticArray

    diags = []
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, _qos(10))
    fast = Twist()
    fast.linear.x = 100.0
    pub_cmd.publish(fast)

    def planner_diag():
        for d in reversed(diags):
            for st in d.status:
                if st.name.startswith("bruce_planner"):
                    return {kv.key: kv.value for kv in st.values}
        return {}

    assert spin_until(node, lambda: int(planner_diag().get("cmd_vel_clamped", 0)) >= 1, 10.0), planner_diag()
    vals = planner_diag()
    assert int(vals["cmd_vel_rejected"]) >= 1 and vals["walking"] == "True"
    assert float(vals["cmd_target"].split(",")[0]) == pytest.approx(0.5)  # max_vx
    # Stale state: no new plans, and the status says why.
    seen = len(status)  # a stale status before this (a loaded machine's late state) is not this one's
    feeding["on"] = False
    assert spin_until(node, lambda: any("stale" in s.reason for s in status[seen:]), 10.0)
    stale = next(s for s in status[seen:] if "stale" in s.reason)
    spin_until(node, lambda: False, 0.3)

    def stamp(m):
        return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9

    # plans still in flight may arrive late on a loaded machine: count by their own stamps
    assert sum(1 for p in plans if stamp(p) > stamp(stale) + 0.01) <= 2
    node.destroy_timer(timer)


def test_a_valid_marked_state_with_nan_or_the_wrong_sizes_gets_no_plan_and_is_counted(ros_domain):
    """plan_on, the planner node's step on a state estimate: a state marked valid with a NaN or a short joint array
    gets no plan (a short array raised in the planner's kinematics before), the reason says why, and it is
    counted; a sound state then plans."""
    import dataclasses

    import rclpy

    from bruce_description.state import RobotStateData
    from bruce_planner.node import PlannerNode

    rclpy.init()
    node = PlannerNode(state_topic=False)
    try:
        robot = desc.default_model()
        good = RobotStateData(valid=True, reason="", base_pos=np.array([0.0, 0.0, 0.42]),
                              q=np.array(robot.stand_joint_positions), contact={"l": True, "r": True})
        t = 1.0
        for bad in (dataclasses.replace(good, q=good.q[:5].copy()),
                    dataclasses.replace(good, dcm=np.array([0.0, math.nan]))):
            bad.time = t
            assert node.plan_on(bad, walking=True) is None
            assert "NaN/inf or the wrong sizes" in node.reason
            t += 0.01
        assert node.rejected_states == 2
        good.time = t
        assert node.plan_on(good, walking=True) is not None
    finally:
        node.node.destroy_node()
        rclpy.shutdown()
