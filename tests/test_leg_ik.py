"""The leg's velocity kinematics used by the joint PD references (eq. 15): the stance leg's joint velocities
that carry the base over a foot at rest, checked against the frame Jacobian."""

import numpy as np
import pinocchio as pin
import pytest

from bruce_common.params import load_node_params
from bruce_description import model as desc
from bruce_wbc.config import NODE_NAME, WBC_PARAMS
from bruce_wbc.controller import Controller
from bruce_wbc.core import yaw_matrix


@pytest.fixture(scope="module")
def controller():
    return Controller(load_node_params(NODE_NAME, WBC_PARAMS))


def random_pose(controller, rng):
    """(q, heading, base rotation): the stand posture at a random heading, tilted and with its joints moved a little."""
    q = controller.core.robot.stand_qpos.copy()
    yaw = rng.uniform(-np.pi, np.pi)
    rot = yaw_matrix(yaw).dot(pin.rpy.rpyToMatrix(*rng.uniform(-0.05, 0.05, 3)))
    quat = pin.Quaternion(rot)
    q[3:7] = quat.x, quat.y, quat.z, quat.w
    q[7:] += rng.uniform(-0.1, 0.1, desc.N_JOINTS)
    return q, yaw, rot


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("side", ["l", "r"])
def test_the_stance_velocity_keeps_the_foot_still_while_the_base_moves_at_the_given_velocity(controller, side, seed):
    rng = np.random.default_rng(seed)
    ik, model = controller.ik, controller.core.model
    q, yaw, rot = random_pose(controller, rng)
    base_vel = rng.uniform(-0.4, 0.4, 3) * np.array([1.0, 1.0, 0.0])
    dq_leg = ik.stance_velocity(q, side, base_vel, yaw)
    v = np.zeros(model.nv)
    v[0:3] = rot.T.dot(base_vel)
    v[6 + desc.LEG_JOINTS[side].start:6 + desc.LEG_JOINTS[side].stop] = dq_leg
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, q, controller.core.ankle_ids[side], pin.LOCAL_WORLD_ALIGNED)
    twist = J.dot(v)
    assert np.linalg.norm(twist[0:3]) < 1e-2 * np.linalg.norm(base_vel)  # the ankle stays (damped least squares)
    pitch_yaw = yaw_matrix(yaw).T.dot(twist[3:6])[1:3]  # the foot's pitch and yaw rates in the heading frame
    assert np.abs(pitch_yaw).max() < 1e-2 * np.linalg.norm(base_vel)
    assert np.abs(dq_leg).max() > 0.1 * np.linalg.norm(base_vel)  # and the joints do move


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("side", ["l", "r"])
def test_the_swing_velocity_gives_the_ankle_and_the_foot_yaw_rate_asked_whatever_the_base_does(controller, side,
                                                                                              seed):
    """The swing leg's velocity reference (eq. 15): with the base moving and turning (its roll, pitch and yaw
    rates random), the leg's joint velocities give the ankle the reference velocity and the foot the reference yaw
    rate in the heading frame, and add no pitch rate to the body's (the swing foot's pitch is compliant). Before
    session 14 the yaw rate was asked of the leg joints alone: a turning base carried the foot round at its own
    yaw rate, whatever the reference."""
    rng = np.random.default_rng(100 + seed)
    ik, model = controller.ik, controller.core.model
    q, yaw, _rot = random_pose(controller, rng)
    v = np.zeros(model.nv)
    v[0:3] = rng.uniform(-0.3, 0.3, 3)
    v[3:6] = rng.uniform(-0.5, 0.5, 3)  # the base's angular velocity (base frame)
    v_ref, yaw_rate = rng.uniform(-0.5, 0.5, 3), rng.uniform(-1.0, 1.0)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    p_here = data.oMf[controller.core.ankle_ids[side]].translation.copy()
    ik.reset()
    q_leg, dq_leg = ik.solve(q, v, side, p_here, v_ref, yaw, yaw_rate)
    q[7 + desc.LEG_JOINTS[side].start:7 + desc.LEG_JOINTS[side].stop] = q_leg  # the rates hold at the reference
    v[6 + desc.LEG_JOINTS[side].start:6 + desc.LEG_JOINTS[side].stop] = dq_leg
    J = pin.computeFrameJacobian(model, data, q, controller.core.ankle_ids[side], pin.LOCAL_WORLD_ALIGNED)
    twist = J.dot(v)
    # damped least squares near the stand posture: within 3 % of the base's own motion (before: its whole rates)
    tol = 0.03 * np.linalg.norm(v[0:6])
    np.testing.assert_allclose(twist[0:3], v_ref, atol=tol)
    pitch_yaw = yaw_matrix(yaw).T.dot(twist[3:6])[1:3]
    base_pitch = yaw_matrix(yaw).T.dot(J[3:6, 0:6].dot(v[0:6]))[1]  # the foot's pitch rate the base alone gives
    np.testing.assert_allclose(pitch_yaw, [base_pitch, yaw_rate], atol=tol)
