"""bruce_wbc core: task blocks against finite differences, (10) against RNEA, static balance,
and standing in MuJoCo with the estimator in the loop."""

import math

import numpy as np
import pinocchio as pin
import pytest

from bruce_common.params import load_node_params
from bruce_common.qp import SOLVED
from bruce_description import model as desc
from bruce_description.joint_command import MODE_DIRECT_FORCE, ActuatorCommand
from bruce_estimator.config import ESTIMATOR_PARAMS
from bruce_estimator.config import NODE_NAME as EST_NODE
from bruce_estimator.core import ComplementaryEstimator, EstimatorSample
from bruce_sim.config import NODE_NAME as SIM_NODE
from bruce_sim.config import SIM_PARAMS
from bruce_sim.physics import SimPhysics
from bruce_wbc.config import NODE_NAME, WBC_PARAMS
from bruce_wbc.core import CONTACTS, WbcReference, WholeBodyController

from .conftest import PARAMS

G = 9.81


def params(over=None, **kw):
    """The WBC's parameters from params/wbc.yaml with overrides (grouped names in ``over``: {"tasks.torso.kp": v})."""
    return load_node_params(NODE_NAME, WBC_PARAMS, PARAMS / "wbc.yaml", {**(over or {}), **kw})


def random_state(seed=0, scale=0.5):
    robot = desc.default_model()
    rng = np.random.default_rng(seed)
    rot = pin.rpy.rpyToMatrix(*rng.normal(0, 0.1, 3))
    return (np.array([0.02, -0.01, 0.42]), rot, rng.normal(0, scale, 3), rng.normal(0, scale, 3),
            robot.stand_joint_positions + rng.normal(0, 0.1, 10), rng.normal(0, scale * 2, 10))


def standing_reference(wbc, p):
    feet = np.mean([wbc.data.oMf[f].translation for f in wbc.contact_ids], axis=0)
    return WbcReference(np.array([feet[0], feet[1], feet[2] + p["stand_com_height"]]), np.zeros(3), np.eye(3),
                        {"l": True, "r": True})


def integrate(wbc, h):
    """Configuration and velocity a step h along v (qdd = 0)."""
    return pin.integrate(wbc.model, wbc.q, wbc.v * h)


def test_set_state_gives_the_model_of_each_new_state():
    """set_state fills views of Pinocchio's data bound once: at every new state they equal a fresh Pinocchio
    computation from the same configuration (the base quaternion included), not the first state's values."""
    wbc = WholeBodyController(params())
    m = wbc.model
    d = m.createData()
    for seed in (1, 2, 3):
        pos, rot, v_lin, w, q, dq = random_state(seed)
        wbc.set_state(pos, rot, v_lin, w, q, dq)
        quat = pin.Quaternion(rot)
        np.testing.assert_allclose(wbc.q[3:7] * np.sign(wbc.q[6]), quat.coeffs() * np.sign(quat.w), atol=1e-12)
        np.testing.assert_array_equal(wbc.q[0:3], pos)
        np.testing.assert_array_equal(wbc.q[7:], q)
        pin.computeAllTerms(m, d, wbc.q, wbc.v)
        pin.updateFramePlacements(m, d)
        for got, want in ((wbc.M, d.M), (wbc.nle, d.nle), (wbc.com, d.com[0]), (wbc.vcom, d.vcom[0]), (wbc.Ag, d.Ag),
                          (wbc.dAg_v, d.dAg.dot(wbc.v)), (wbc.hg, d.Ag.dot(wbc.v))):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
        for side, fid in wbc.ankle_ids.items():
            np.testing.assert_allclose(wbc.pos_ankle[side], d.oMf[fid].translation, atol=1e-12)
            np.testing.assert_allclose(wbc.rot_ankle[side], d.oMf[fid].rotation, atol=1e-12)
        np.testing.assert_array_equal(wbc.J_base[0:3, 0:3], rot)
        np.testing.assert_array_equal(wbc.J_base[3:6, 3:6], rot)
        np.testing.assert_array_equal(wbc.vel_base, np.r_[v_lin, w])


def test_task_jacobians_and_drifts_match_finite_differences():
    p = params()
    wbc = WholeBodyController(p)
    state = random_state(1)
    wbc.set_state(*state)
    ref = standing_reference(wbc, p)
    ref.swing_pos = {"r": (np.zeros(3), np.zeros(3), np.zeros(3))}
    yaw = 0.4  # the swing orientation task's rows are in this heading frame
    ref.swing_yaw = {"r": yaw}
    heading = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
    base = {name: (J.copy(), drift.copy()) for name, J, drift, _a, _w in wbc.tasks(ref)}
    assert {"swing_orientation_r", "swing_r", "torso", "linear_momentum"} <= set(base)
    q0, v0 = wbc.q.copy(), wbc.v.copy()
    m, d = wbc.model, wbc.model.createData()
    h = 1e-6

    def task_velocity(q, v):
        """The task-space velocities, computed independently of the controller's matrices."""
        pin.forwardKinematics(m, d, q, v)
        pin.updateFramePlacements(m, d)
        pin.ccrba(m, d, q, v)
        out = {"linear_momentum": d.hg.linear.copy(), "angular_momentum": d.hg.angular.copy(),
               "torso": pin.getFrameVelocity(m, d, wbc.base_id, pin.LOCAL_WORLD_ALIGNED).angular.copy()}
        for j in range(len(CONTACTS)):
            out[f"contact_{j}"] = pin.getFrameVelocity(m, d, wbc.contact_ids[j], pin.LOCAL_WORLD_ALIGNED).linear.copy()
        ankle = pin.getFrameVelocity(m, d, wbc.ankle_ids["r"], pin.LOCAL_WORLD_ALIGNED)
        out["swing_r"] = ankle.linear.copy()
        out["swing_orientation_r"] = heading.T @ ankle.angular  # the foot's rate in the heading frame
        return out

    vel0 = task_velocity(q0, v0)
    vel1 = task_velocity(pin.integrate(m, q0, v0 * h), v0)  # along the motion, qdd = 0: the drift
    rng = np.random.default_rng(2)
    dv = rng.normal(size=wbc.nv)
    vel2 = task_velocity(q0, v0 + h * dv)  # a velocity change: the Jacobian
    for name, (J, drift) in base.items():
        np.testing.assert_allclose(J @ v0, vel0[name], atol=1e-9, err_msg=name)
        np.testing.assert_allclose((vel2[name] - vel0[name]) / h, J @ dv, atol=2e-4, err_msg=name)
        np.testing.assert_allclose((vel1[name] - vel0[name]) / h, drift, atol=2e-3 * (1 + np.abs(drift).max()),
                                   err_msg=name)


def test_every_tasks_desired_acceleration_is_its_pd_law_computed_independently():
    """Each task block's a_des against its law (Table II, eqs. 9, 12, 13, 14) written here from Pinocchio's own
    quantities (pin.log3, frame velocities, ccrba), not from the controller's kernels: every task of the registry
    is checked, with every gain made distinct so a swapped axis or gain shows."""
    from bruce_wbc.core import TASKS

    over = {f"tasks.{k}": list(v) for k, v in {
        "linear_momentum.kp": (3.0, 4.0, 50.0), "linear_momentum.kd": (5.0, 6.0, 7.0),
        "angular_momentum.kd": (8.0, 9.0, 1.5), "torso.kp": (400.0, 300.0, 200.0), "torso.kd": (21.0, 22.0, 23.0),
        "swing.kp": (110.0, 120.0, 130.0), "swing.kd": (11.0, 12.0, 13.0), "swing_orientation.w": (0.5, 1.0, 1.0),
        "swing_orientation.kp": (40.0, 50.0, 60.0), "swing_orientation.kd": (4.0, 5.0, 6.0)}.items()}
    p = params(over)
    wbc = WholeBodyController(p)
    wbc.set_state(*random_state(4))
    rng = np.random.default_rng(5)
    c_ref, v_ref, a_ff = wbc.com + rng.normal(0, 0.02, 3), rng.normal(0, 0.1, 3), rng.normal(0, 0.5, 3)
    torso_ref = pin.rpy.rpyToMatrix(0.05, -0.04, 0.3)
    sw_p, sw_v, sw_a = rng.normal(0, 0.05, 3) + wbc.pos_ankle["r"], rng.normal(0, 0.2, 3), rng.normal(0, 1.0, 3)
    yaw, yaw_rate, yaw_acc = 0.25, 0.7, -3.0  # the swing foot's yaw reference, its rate and acceleration
    ref = WbcReference(c_ref, v_ref, torso_ref, {"l": True, "r": False}, {"r": (sw_p, sw_v, sw_a)}, {"r": yaw},
                       a_ff, {"r": (yaw_rate, yaw_acc)})
    got = {name: a for name, _J, _d, a, _w in wbc.tasks(ref)}
    m, d, q, v = wbc.model, wbc.model.createData(), wbc.q, wbc.v
    pin.forwardKinematics(m, d, q, v)
    pin.updateFramePlacements(m, d)
    pin.ccrba(m, d, q, v)
    c, vc = pin.centerOfMass(m, d, q, v), d.vcom[0].copy()
    t = p.tasks  # the gains as the controller reads them: p.tasks.<task>.<gain>
    assert t.torso.kp == over["tasks.torso.kp"]
    mass = pin.computeTotalMass(m)

    def frame_vel(fid):
        return pin.getFrameVelocity(m, d, fid, pin.LOCAL_WORLD_ALIGNED)

    R_base, R_ankle = d.oMf[wbc.base_id].rotation, d.oMf[wbc.ankle_ids["r"]].rotation
    H = pin.rpy.rpyToMatrix(0.0, 0.0, yaw)
    target = H @ wbc.robot_foot_offset
    expected = {
        "linear_momentum": mass * (a_ff + np.asarray(t.linear_momentum.kp) * (c_ref - c)
                                   + np.asarray(t.linear_momentum.kd) * (v_ref - vc)),
        "angular_momentum": -np.asarray(t.angular_momentum.kd) * d.hg.angular,
        "torso": np.asarray(t.torso.kp) * (R_base @ pin.log3(R_base.T @ torso_ref))
        - np.asarray(t.torso.kd) * frame_vel(wbc.base_id).angular,
        "swing_r": sw_a + np.asarray(t.swing.kp) * (sw_p - d.oMf[wbc.ankle_ids["r"]].translation)
        + np.asarray(t.swing.kd) * (sw_v - frame_vel(wbc.ankle_ids["r"]).linear),
        "swing_orientation_r": np.array([0.0, 0.0, yaw_acc])
        + np.asarray(t.swing_orientation.kp) * (H.T @ R_ankle @ pin.log3(R_ankle.T @ target))
        + np.asarray(t.swing_orientation.kd) * (np.array([0.0, 0.0, yaw_rate])
                                                - H.T @ frame_vel(wbc.ankle_ids["r"]).angular),
        "contact_0": np.zeros(3), "contact_1": np.zeros(3),  # the left (stance) foot's toe and heel: held still
    }
    task_of = {"swing_r": "swing", "swing_orientation_r": "swing_orientation", "contact_0": "contact",
               "contact_1": "contact"}
    assert {task_of.get(n, n) for n in expected} == {t.name for t in TASKS}, "a task has no independent law here"
    assert set(got) == set(expected)
    for name, a in expected.items():
        np.testing.assert_allclose(got[name], a, rtol=1e-9, atol=1e-9, err_msg=name)


def test_every_task_reads_its_parameter_group_and_every_group_is_a_task():
    """One place for a task's gain names (bruce_wbc.config.TASK_GAINS): the registry's tasks are its tasks, the
    schema's tasks.* names are theirs, and each task holds its group's values in its kernel's order."""
    from bruce_wbc.config import TASK_GAINS
    from bruce_wbc.core import TASKS

    assert [cls.name for cls in TASKS] == list(TASK_GAINS)
    assert {q.name for q in WBC_PARAMS if q.name.startswith("tasks.")} == {
        f"tasks.{cls.name}.{g}" for cls in TASKS for g in cls.gains}
    p = params()
    wbc = WholeBodyController(p)
    for task in wbc.tasks_list:
        group = p.group(f"tasks.{task.name}")
        assert set(group) == set(task.gains)
        for g, value in zip(task.gains, task.g):
            np.testing.assert_array_equal(value, group[g], err_msg=f"{task.name}.{g}")


def test_torques_of_eq10_equal_rnea_with_the_solved_accelerations_and_forces():
    p = params()
    wbc = WholeBodyController(p)
    wbc.set_state(*random_state(3, scale=0.2))
    out = wbc.solve(standing_reference(wbc, p))
    assert out.status == SOLVED
    m, d = wbc.model, wbc.model.createData()
    fext = pin.StdVec_Force()
    for _ in range(m.njoints):
        fext.append(pin.Force.Zero())
    tau_rnea = pin.rnea(m, d, wbc.q, wbc.v, out.qdd)
    for j, fid in enumerate(wbc.contact_ids):
        J = pin.computeFrameJacobian(m, d, wbc.q, fid, pin.LOCAL_WORLD_ALIGNED)[0:3]
        tau_rnea = tau_rnea - J.T @ out.forces[j]
    assert np.abs(tau_rnea[0:6]).max() < 1e-8  # (8b) holds
    # (10) and its clamp: every joint's torque is RNEA's, saturated at the actuator limit
    np.testing.assert_allclose(out.tau, np.clip(tau_rnea[6:], -desc.TORQUE_LIMIT, desc.TORQUE_LIMIT), atol=1e-8)
    assert np.abs(out.tau).max() <= desc.TORQUE_LIMIT


def test_eq10_torques_saturate_at_the_actuator_limit():
    """A state that asks for more than the BEARs give: the clamp itself (not masked out)."""
    p = params()
    wbc = WholeBodyController(p)
    wbc.set_state(*random_state(5, scale=3.0))
    ref = standing_reference(wbc, p)
    ref.com_pos[2] += 0.3  # a large height error: big accelerations, big torques
    out = wbc.solve(ref)
    assert out.status == SOLVED
    m, d = wbc.model, wbc.model.createData()
    tau = pin.rnea(m, d, wbc.q, wbc.v, out.qdd)
    for j, fid in enumerate(wbc.contact_ids):
        tau = tau - pin.computeFrameJacobian(m, d, wbc.q, fid, pin.LOCAL_WORLD_ALIGNED)[0:3].T @ out.forces[j]
    over = np.abs(tau[6:]) > desc.TORQUE_LIMIT
    assert over.any(), np.abs(tau[6:]).max()  # the case really saturates
    np.testing.assert_allclose(out.tau[over], np.sign(tau[6:][over]) * desc.TORQUE_LIMIT, atol=1e-12)


def test_static_double_support_balances_gravity_with_gravity_compensation_torques():
    p = params()
    wbc = WholeBodyController(p)
    robot = desc.default_model()
    wbc.set_state(robot.stand_qpos[0:3], np.eye(3), np.zeros(3), np.zeros(3), robot.stand_joint_positions,
                  np.zeros(10))
    ref = standing_reference(wbc, p)
    ref.com_pos = wbc.com.copy()  # already at the reference: nothing to accelerate
    out = wbc.solve(ref)
    assert out.status == SOLVED
    assert out.forces[:, 2].sum() == pytest.approx(wbc.mass * G, rel=1e-3)
    np.testing.assert_allclose(out.qdd, 0.0, atol=2e-2)
    # gravity compensation: tau = g(q) - Jc^T f on the joints, with qdd ~ 0
    m, d = wbc.model, wbc.model.createData()
    grav = pin.computeGeneralizedGravity(m, d, wbc.q)
    np.testing.assert_allclose(out.tau, (grav - wbc.jc.T @ out.forces.ravel())[6:], atol=0.05)
    mu = p["friction"]
    for f in out.forces:  # friction pyramid and bounds (11)
        assert p["f_min"] - 1e-6 <= f[2] <= p["f_max"] + 1e-6
        assert abs(f[0]) <= mu * f[2] + 1e-6 and abs(f[1]) <= mu * f[2] + 1e-6


def test_swing_foot_gets_no_force():
    p = params()
    wbc = WholeBodyController(p)
    wbc.set_state(*random_state(4, scale=0.1))
    ref = standing_reference(wbc, p)
    ref.stance = {"l": True, "r": False}
    ref.swing_pos = {"r": (wbc.data.oMf[wbc.ankle_ids["r"]].translation + [0, 0, 0.03], np.zeros(3), np.zeros(3))}
    out = wbc.solve(ref)
    assert out.status == SOLVED
    np.testing.assert_allclose(out.forces[2:], 0.0, atol=1e-7)


def _single_stance_cop(cop_w: float):
    """The stance foot's centre of pressure along the foot, from the sole centre, in one single-stance solve
    (the swing foot lifted 3 cm, the CoM 1 cm ahead of the stance foot's reference so that the ankle is needed)."""
    p = params(cop_w=cop_w)
    wbc = WholeBodyController(p)
    wbc.set_state(*random_state(4, scale=0.1))
    ref = standing_reference(wbc, p)
    ref.stance = {"l": True, "r": False}
    ref.com_pos[0] += 0.01
    ref.swing_pos = {"r": (wbc.data.oMf[wbc.ankle_ids["r"]].translation + [0, 0, 0.03], np.zeros(3), np.zeros(3))}
    out = wbc.solve(ref)
    assert out.status == SOLVED
    toe, heel = (wbc.data.oMf[wbc.contact_ids[j]].translation for j in (0, 1))  # left toe, left heel
    along = (toe - heel)[:2] / np.linalg.norm((toe - heel)[:2])
    fz = out.forces[0:2, 2]
    cop = (fz[0] * toe[:2] + fz[1] * heel[:2]) / fz.sum()
    return float((cop - 0.5 * (toe[:2] + heel[:2])).dot(along)), out


def test_the_stance_cop_task_puts_the_centre_of_pressure_at_the_sole_centre_and_keeps_the_dynamics():
    off, free = _single_stance_cop(0.0)
    on, pinned = _single_stance_cop(1e5)
    assert abs(off) > 0.005  # without it the QP uses the ankle: the CoP 5 mm or more from the sole centre
    assert abs(on) < 0.05 * abs(off)  # the LIPM's pivot
    for out in (free, pinned):  # still a solution of (8b) and (11): the floating-base rows hold, no pulling
        assert out.floating_base_residual < 1e-6
        assert (out.forces[0:2, 2] >= 0.0).all()


@pytest.fixture(scope="module")
def standing_run():
    """30 s standing in MuJoCo (sensor noise on) with the estimator; a 2 cm CoM height step at 15 s."""
    p = params()
    sim = SimPhysics(load_node_params(SIM_NODE, SIM_PARAMS, PARAMS / "sim.yaml", {"sensor_noise": True}))
    est = ComplementaryEstimator(load_node_params(EST_NODE, ESTIMATOR_PARAMS, PARAMS / "estimator.yaml"))
    est.reset(base_pos=sim.ground_truth().base_pos)
    wbc = WholeBodyController(p)
    stand = ActuatorCommand(MODE_DIRECT_FORCE, sim.robot.stand_joint_positions, np.zeros(10), np.zeros(10),
                            np.full(10, 60.0), np.full(10, 1.0))
    ref, log = None, {"tilt": [], "com_z": [], "ref_z": [], "residual": [], "friction": [], "status": []}
    n = desc.N_JOINTS
    while sim.time < 30.0:
        s = sim.sensors()
        e = est.update(EstimatorSample(s.time, s.q, s.dq, s.gyro, s.accel, s.contacts))
        if not e.valid:
            sim.set_command(stand)
            sim.step()
            continue
        wbc.set_state(e.base_pos, e.base_rot, e.base_linvel, e.base_angvel, e.q, e.dq)
        if ref is None:
            ref = standing_reference(wbc, p)
        if sim.time >= 15.0 and "stepped" not in log:
            ref.com_pos[2] -= 0.02
            log["stepped"] = sim.time
        out = wbc.solve(ref)
        f = out.forces
        log["status"].append(out.status)
        log["residual"].append(out.floating_base_residual)
        log["friction"].append(max(np.abs(f[:, 0:2]).max(axis=1) - p["friction"] * f[:, 2]))
        sim.set_command(ActuatorCommand(MODE_DIRECT_FORCE, e.q.copy(), np.zeros(n), out.tau, np.full(n, p["joint_kp"]),
                                        np.full(n, p["joint_kd"])))
        sim.step()
        log["tilt"].append(math.degrees(sim.torso_tilt()))
        log["com_z"].append((sim.time, sim.ground_truth().com_pos[2]))
        log["ref_z"].append(ref.com_pos[2])
    return log


def test_stands_30_s_with_the_torso_within_2_deg(standing_run):
    assert all(s == 1 for s in standing_run["status"])
    assert max(standing_run["tilt"]) < 2.0


def test_constraints_hold_at_every_closed_loop_solve(standing_run):
    assert max(standing_run["residual"]) < 1e-8  # floating-base equality (8b)
    assert max(standing_run["friction"]) < 1e-6  # friction pyramid (11)


def test_tracks_a_com_height_step(standing_run):
    t_step = standing_run["stepped"]
    before = [z for t, z in standing_run["com_z"] if t_step - 1.0 < t < t_step]
    after = [z for t, z in standing_run["com_z"] if t > t_step + 1.0]
    assert np.mean(before) - np.mean(after) == pytest.approx(0.02, abs=0.001)  # measured 20.07 mm
    assert np.std(after) < 1e-3
