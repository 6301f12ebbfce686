"""One robot model: MuJoCo and Pinocchio agree, and the stand pose is physical."""

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from bruce_description import generate
from bruce_description import model as desc

RNG_SEED = 7


@pytest.fixture(scope="module")
def robot():
    return desc.RobotModel()


def random_states(robot, n):
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(n):
        qpos = robot.stand_qpos.copy()
        qpos[0:3] += rng.normal(0, 0.2, 3)
        quat = rng.normal(size=4)
        qpos[3:7] = quat / np.linalg.norm(quat)
        qpos[7:] = rng.uniform(robot.limits.lower, robot.limits.upper)
        yield qpos, rng.normal(0, 2.0, robot.pin_model.nv)


def test_committed_mjcf_is_generated_from_the_link_table():
    assert generate.MJCF_PATH.read_text() == generate.generate()


def test_one_gravity_in_the_mjcf_mujoco_and_pinocchio(robot):
    """desc.GRAVITY, which the estimator, planner, WBC and tools use, is the MJCF's gravity, and Pinocchio's."""
    assert robot.mj_model().opt.gravity.tolist() == [0.0, 0.0, -desc.GRAVITY]
    assert robot.pin_model.gravity.linear.tolist() == [0.0, 0.0, -desc.GRAVITY]


def test_joint_order_and_sizes(robot):
    m = robot.mj_model()
    assert (m.nq, m.nv, m.nu) == (17, 16, 10)
    assert tuple(m.joint(i).name for i in range(1, m.njnt)) == desc.JOINT_NAMES
    assert tuple(m.actuator(i).name for i in range(m.nu)) == desc.JOINT_NAMES
    assert robot.pin_model.nq == 17 and robot.pin_model.nv == 16


def test_total_mass_matches_the_v16_model(robot):
    m = robot.mj_model()
    assert m.body_mass.sum() == pytest.approx(4.4497, abs=1e-3)
    assert robot.total_mass == pytest.approx(m.body_mass.sum(), abs=1e-12)


def test_limits_match_the_reference_table(robot):
    lim = robot.limits
    for i, name in enumerate(desc.JOINT_NAMES):
        lo, hi = generate.JOINT_LIMITS[name[:-2]]
        assert lim.lower[i] == pytest.approx(lo) and lim.upper[i] == pytest.approx(hi)
    m = robot.mj_model()
    np.testing.assert_allclose(m.actuator_forcerange, [[-10.5, 10.5]] * 10)
    np.testing.assert_allclose(m.dof_armature[6:], 0.00182)


def test_mujoco_and_pinocchio_agree_at_random_states(robot):
    m = robot.mj_model()
    d = mujoco.MjData(m)
    pm = robot.pin_model
    pd = pm.createData()
    frames = ["toe_r", "heel_r", "toe_l", "heel_l", "ankle_r", "ankle_l", "sole_r", "sole_l", "imu"]
    for qpos, qvel in random_states(robot, 10):
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        q, v = desc.mj_to_pin_q(qpos), desc.mj_to_pin_v(qpos, qvel)
        # velocity maps qvel = T v with T = diag(R, I); forces map tau_mj = T^-T tau_pin
        rot = desc.quat_to_matrix_wxyz(qpos[3:7])
        t_inv = np.eye(16)
        t_inv[0:3, 0:3] = rot.T
        m_mj = np.zeros((16, 16))
        mujoco.mj_fullM(m, d, m_mj)
        m_pin = pin.crba(pm, pd, q)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        np.testing.assert_allclose(t_inv.T @ m_pin @ t_inv, m_mj, atol=1e-9)
        # bias: b_mj = T^-T b_pin - M_mj dT/dt v, with dT/dt v = [R (w x v_lin); 0]
        t_dot_v = np.zeros(16)
        t_dot_v[0:3] = rot @ np.cross(v[3:6], v[0:3])
        b_pin = pin.rnea(pm, pd, q, v, np.zeros(16))
        np.testing.assert_allclose(t_inv.T @ b_pin - m_mj @ t_dot_v, d.qfrc_bias, atol=1e-9)
        pin.framesForwardKinematics(pm, pd, q)
        for f in frames:
            np.testing.assert_allclose(pd.oMf[pm.getFrameId(f)].translation, d.site(f).xpos, atol=1e-9)
        np.testing.assert_allclose(pin.centerOfMass(pm, pd, q), d.subtree_com[1], atol=1e-9)


def test_velocity_conversion_round_trip(robot):
    for qpos, qvel in random_states(robot, 3):
        q = desc.mj_to_pin_q(qpos)
        np.testing.assert_allclose(desc.pin_to_mj_q(q), qpos)
        np.testing.assert_allclose(desc.pin_to_mj_v(q, desc.mj_to_pin_v(qpos, qvel)), qvel, atol=1e-12)


def test_stand_keyframe_puts_soles_on_ground_and_com_over_the_feet(robot):
    m = robot.mj_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("stand").id)
    mujoco.mj_forward(m, d)
    soles = {s: d.site(s).xpos.copy() for s in ("toe_r", "heel_r", "toe_l", "heel_l")}
    for name, p in soles.items():
        assert abs(p[2]) < 1e-9, name
    com = d.subtree_com[1]
    assert soles["heel_r"][0] < com[0] < soles["toe_r"][0]
    assert soles["toe_r"][1] < com[1] < soles["toe_l"][1]
    assert 0.30 < com[2] < 0.40
    # torso upright, feet flat (toe and heel at the same height), ankles as the reference says
    np.testing.assert_allclose(d.qpos[3:7], [1, 0, 0, 0])
    for s in desc.SIDES:
        ankle_in_base = d.site(f"ankle_{s}").xpos - d.qpos[0:3]
        assert 0.03 <= ankle_in_base[0] <= 0.07
        assert abs(abs(ankle_in_base[1]) - 0.0759) < 1e-3
        assert ankle_in_base[2] == pytest.approx(-0.40, abs=1e-9)
    assert math.isclose(robot.stand_qpos[2], 0.4245, abs_tol=1e-9)


def test_joint_order_takes_a_messages_joints_in_the_models_order_and_refuses_what_lacks_one():
    from bruce_description.joint_order import JointOrder, JointOrderError

    order = JointOrder()
    names = ["extra"] + list(reversed(desc.JOINT_NAMES))  # another order, and a joint the robot does not have
    pos = np.arange(len(names), dtype=float)
    (q,) = order.take(names, pos)
    assert [names[int(i)] for i in q] == list(desc.JOINT_NAMES)
    (q2,) = order.take(list(names), pos)  # an equal list, not the same object: the same order
    np.testing.assert_array_equal(q2, q)
    with pytest.raises(JointOrderError, match="values for"):  # positions without a value per name
        order.take(names, pos, pos[:5])
    with pytest.raises(JointOrderError, match=desc.JOINT_NAMES[3]):
        order.take([n for n in names if n != desc.JOINT_NAMES[3]], pos[:-1])
    (q3,) = order.take(names, pos)  # the complete names again: taken again
    np.testing.assert_array_equal(q3, q)


def test_a_robot_state_message_round_trips_and_a_non_unit_orientation_makes_it_invalid():
    from bruce_description.state import RobotStateData, state_from_msg, state_to_msg
    from bruce_msgs.msg import RobotState

    rot = pin.rpy.rpyToMatrix(0.1, -0.2, 0.3)
    s = RobotStateData(time=0.0, valid=True, reason="", base_pos=np.array([0.1, 0.2, 0.4]), base_rot=rot,
                       q=np.linspace(-0.5, 0.5, desc.N_JOINTS), dcm=np.array([0.01, -0.02]))
    msg = RobotState()
    state_to_msg(s, msg)
    back = state_from_msg(msg)
    assert back.valid
    np.testing.assert_allclose(back.base_rot, rot, atol=1e-12)
    np.testing.assert_array_equal(back.q, s.q)
    for w, x in ((0.0, 0.0), (1.2, 0.3), (math.nan, 0.0)):  # zero, too long, NaN
        msg.base_pose.orientation.w, msg.base_pose.orientation.x = w, x
        msg.base_pose.orientation.y = msg.base_pose.orientation.z = 0.0
        bad = state_from_msg(msg)
        assert not bad.valid and "unit quaternion" in bad.reason


def test_the_quaternion_of_a_rotation_matrix_matches_pinocchios_in_every_branch_of_shepperds_method():
    from bruce_description.state import matrix_to_quat_wxyz

    rng = np.random.default_rng(3)
    rotations = [pin.exp3(rng.normal(size=3)) for _ in range(50)]
    rotations += [pin.exp3(3.1 * axis) for axis in np.eye(3)]  # near pi: the trace negative, each diagonal largest
    for R in rotations:
        w, x, y, z = matrix_to_quat_wxyz(R)
        ref = pin.Quaternion(R)  # x, y, z, w
        sign = 1.0 if ref.w >= 0.0 else -1.0
        assert w >= 0.0
        np.testing.assert_allclose([x, y, z, w], sign * ref.coeffs(), atol=1e-12)
