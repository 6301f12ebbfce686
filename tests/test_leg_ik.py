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


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("side", ["l", "r"])
def test_the_stance_velocity_keeps_the_foot_still_while_the_base_moves_at_the_given_velocity(controller, side, seed):
    rng = np.random.default_rng(seed)
    ik, model = controller.ik, controller.core.model
    q = controller.core.robot.stand_qpos.copy()
    yaw = rng.uniform(-np.pi, np.pi)
    rot = yaw_matrix(yaw).dot(pin.rpy.rpyToMatrix(*rng.uniform(-0.05, 0.05, 3)))
    quat = pin.Quaternion(rot)
    q[3:7] = quat.x, quat.y, quat.z, quat.w
    q[7:] += rng.uniform(-0.1, 0.1, desc.N_JOINTS)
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
