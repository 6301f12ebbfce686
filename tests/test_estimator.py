"""bruce_estimator core: attitude filter, leg kinematics, robustness, and accuracy against MuJoCo."""

import math

import numpy as np
import pinocchio as pin
import pytest

from bruce_common.params import load_node_params
from bruce_description import model as desc
from bruce_description.joint_command import MODE_DIRECT_FORCE, ActuatorCommand
from bruce_estimator.config import ESTIMATOR_PARAMS
from bruce_estimator.config import NODE_NAME as EST_NODE
from bruce_estimator.core import ComplementaryEstimator, EstimatorSample
from bruce_sim.config import NODE_NAME as SIM_NODE
from bruce_sim.config import SIM_PARAMS
from bruce_sim.physics import SimPhysics

from .conftest import PARAMS

G = np.array([0.0, 0.0, 9.81])
ALL_CONTACT = np.ones(4, dtype=bool)


def make_est(**over):
    return ComplementaryEstimator(load_node_params(EST_NODE, ESTIMATOR_PARAMS, PARAMS / "estimator.yaml", over))


def sample(t, q=None, dq=None, gyro=None, accel=None, contacts=ALL_CONTACT):
    q = desc.default_model().stand_joint_positions if q is None else q
    return EstimatorSample(t, q, np.zeros(10) if dq is None else dq, np.zeros(3) if gyro is None else gyro,
                           G.copy() if accel is None else accel, contacts)


def tilt_error(rot_a, rot_b) -> float:
    return math.acos(np.clip(rot_a[:, 2] @ rot_b[:, 2], -1, 1))


def test_attitude_converges_from_a_wrong_guess_at_the_gain_rate():
    """Mahony correction: the tilt error obeys d(theta)/dt = -k sin(theta), so
    tan(theta/2) decays as exp(-k t)."""
    est = make_est(gyro_bias_gain=0.0, accel_gate=20.0)
    k = est.p["orientation_gain"]
    theta0 = math.radians(30)
    est.reset(base_rot=pin.rpy.rpyToMatrix(theta0, 0.0, 0.0))
    dt = 0.001
    for i in range(1, 3001):
        est.update(sample(i * dt))
        if i in (500, 1000, 2000, 3000):
            expected = 2 * math.atan(math.tan(theta0 / 2) * math.exp(-k * i * dt))
            assert tilt_error(est.state.base_rot, np.eye(3)) == pytest.approx(expected, rel=0.02, abs=1e-4)


def test_initial_attitude_comes_from_gravity_and_waits_for_a_quiet_robot():
    est = make_est()
    rot = pin.rpy.rpyToMatrix(0.1, -0.2, 0.0)
    f = rot.T @ G
    n = est.p["init_samples"]
    for i in range(n - 1):
        assert not est.update(sample(i * 0.001, accel=f)).valid
    est.update(sample(n * 0.001, accel=f * 1.2))  # a jolt restarts the quiet window
    for i in range(n):
        est.update(sample((n + 1 + i) * 0.001, accel=f))
    assert not est.state.valid  # initialised on this sample: valid from the next one
    est.update(sample((2 * n + 2) * 0.001, accel=f))
    assert est.state.valid
    assert tilt_error(est.state.base_rot, rot) < 1e-6  # acos resolution near 1
    # base height from the feet: the lowest sole point of the tilted robot on z = 0
    robot = desc.default_model()
    model, data = robot.pin_model, robot.pin_data()
    q_pin = pin.neutral(model)
    q_pin[3:7] = pin.Quaternion(rot).coeffs()
    q_pin[7:] = robot.stand_joint_positions
    pin.framesForwardKinematics(model, data, q_pin)
    lowest = min(data.oMf[robot.frame_id(f)].translation[2] for s in "lr" for f in desc.CONTACT_FRAMES[s])
    assert est.state.base_pos[2] == pytest.approx(-lowest, abs=1e-9)


def test_point_velocities_match_finite_differences_of_the_kinematics():
    est = make_est()
    rng = np.random.default_rng(4)
    robot = desc.default_model()
    q = robot.stand_joint_positions + rng.normal(0, 0.2, 10)
    dq = rng.normal(0, 1.0, 10)
    h = 1e-7
    est._update_kinematics(sample(0.0, q=q, dq=dq))
    pts, vel = {s: est._pts[s].copy() for s in "lr"}, {s: est._pts_vel[s].copy() for s in "lr"}
    com, vcom = est._com_b.copy(), est._vcom_b.copy()
    est._update_kinematics(sample(0.0, q=q + h * dq, dq=dq))
    for s in "lr":
        np.testing.assert_allclose((est._pts[s] - pts[s]) / h, vel[s], atol=1e-5)
    np.testing.assert_allclose((est._com_b - com) / h, vcom, atol=1e-5)


def test_kinematic_base_velocity_is_exact_when_the_stance_foot_is_still():
    """Pick a base twist, solve joint rates that keep the left sole still: the
    estimator's kinematic velocity must return the base velocity."""
    robot = desc.default_model()
    model, data = robot.pin_model, robot.pin_data()
    rng = np.random.default_rng(5)
    q = robot.stand_joint_positions + rng.normal(0, 0.1, 10)
    rot = pin.rpy.rpyToMatrix(0.05, -0.1, 0.3)
    v_world, w_world = np.array([0.2, -0.1, 0.05]), np.array([0.1, 0.3, -0.2])
    q_pin = pin.neutral(model)
    q_pin[3:7] = pin.Quaternion(rot).coeffs()
    q_pin[7:] = q
    fid = robot.frame_id("sole_l")
    pin.computeJointJacobians(model, data, q_pin)
    pin.updateFramePlacements(model, data)
    jac = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[0:3]
    v_base = np.r_[rot.T @ v_world, rot.T @ w_world]
    dq = np.zeros(10)
    left = slice(5, 10)  # left leg joints (6+5 .. 6+10 in v)
    dq[left] = np.linalg.lstsq(jac[:, 11:16], -jac[:, 0:6] @ v_base, rcond=None)[0]
    assert np.linalg.norm(jac @ np.r_[v_base, dq]) < 1e-12  # the sole is still
    est = make_est()  # dt = 0 below: the velocity is set to the kinematic one
    est.reset(base_rot=rot)
    est._omega_body = rot.T @ w_world
    est._update_kinematics(sample(0.0, q=q, dq=dq))
    est.anchors["l"], est._debounced["l"] = np.zeros(3), 2  # left sole centre anchored
    est.state.base_angvel = w_world
    est._update_translation(0.0, rot.T @ G)
    np.testing.assert_allclose(est.state.base_linvel, v_world, atol=1e-10)


def test_nan_and_inf_samples_are_rejected_and_change_nothing():
    est = make_est()
    est.reset(base_rot=np.eye(3))
    for i in range(10):
        est.update(sample(i * 0.001))
    before = (est.state.base_pos.copy(), est.state.base_rot.copy(), est.state.time)
    for bad in (dict(q=np.full(10, math.nan)), dict(gyro=np.array([math.inf, 0, 0])),
                dict(accel=np.array([0, math.nan, 9.8]))):
        est.update(sample(0.02, **bad))
    assert est.rejected_samples == 3
    np.testing.assert_array_equal(est.state.base_pos, before[0])
    np.testing.assert_array_equal(est.state.base_rot, before[1])
    assert est.state.time == before[2]


def test_stale_inputs_flag_the_state_invalid():
    est = make_est()
    est.reset(base_rot=np.eye(3))
    est.update(sample(1.0))
    assert est.state.valid and not est.check_stale(1.0 + 0.5 * est.p["input_timeout_s"])
    assert est.check_stale(1.0 + 2 * est.p["input_timeout_s"])
    assert not est.state.valid and "stale" in est.state.reason


def test_flight_and_contact_chatter_do_not_make_the_position_jump():
    est = make_est()
    est.reset(base_rot=np.eye(3), base_pos=[0, 0, 0.42])
    t = 0.0
    for _ in range(200):
        t += 0.001
        est.update(sample(t))
    p0 = est.state.base_pos.copy()
    rng = np.random.default_rng(1)
    for i in range(400):  # chattering switches, then 50 ms with both feet off the ground
        t += 0.001
        c = rng.random(4) < 0.5 if i < 300 else np.zeros(4, dtype=bool)
        est.update(sample(t, contacts=c))
        assert np.linalg.norm(est.state.base_pos - p0) < 2e-3
    assert not any(est.state.contact.values())


@pytest.fixture(scope="module")
def ground_truth_run():
    """10 s in MuJoCo with sensor noise: PD-held stand, a scripted squat, and a push."""
    sim = SimPhysics(load_node_params(SIM_NODE, SIM_PARAMS, PARAMS / "sim.yaml", {"sensor_noise": True}))
    est = make_est()
    est.reset(base_pos=sim.ground_truth().base_pos)  # the odometry frame starts at the robot
    stand = sim.robot.stand_joint_positions
    import mujoco

    errs = {"ori": [], "vel": [], "com": [], "dcm": []}
    pushes = [(3.0, [8.0, 0.0, 0.0]), (6.0, [0.0, 6.0, 0.0])]
    while sim.time < 10.0 - 1e-9:
        t = sim.time
        a = 0.15 * math.sin(2 * math.pi * (t - 0.5)) if t > 0.5 else 0.0
        ad = 0.15 * 2 * math.pi * math.cos(2 * math.pi * (t - 0.5)) if t > 0.5 else 0.0
        q, dq = stand.copy(), np.zeros(10)
        for off in (0, 5):  # squat: hip, knee, ankle pitch together, feet flat
            q[off + 1] += a
            q[off + 3] -= 2 * a
            q[off + 4] += a
            dq[off + 1] += ad
            dq[off + 3] -= 2 * ad
            dq[off + 4] += ad
        if pushes and t >= pushes[0][0] - 1e-9:
            sim.apply_push(pushes.pop(0)[1], 0.1)
        sim.set_command(ActuatorCommand(MODE_DIRECT_FORCE, q, dq, np.zeros(10), np.full(10, 60.0), np.full(10, 1.0)))
        sim.step()
        s = sim.sensors()
        e = est.update(EstimatorSample(s.time, s.q, s.dq, s.gyro, s.accel, s.contacts))
        g = sim.ground_truth()
        if e.valid:
            rot = desc.quat_to_matrix_wxyz(g.base_quat_wxyz)
            errs["ori"].append(math.degrees(np.linalg.norm(pin.log3(rot.T @ e.base_rot))))
            errs["vel"].append(np.linalg.norm(g.base_linvel - e.base_linvel))
            errs["com"].append(np.linalg.norm(g.com_pos - e.com_pos))
            mujoco.mj_subtreeVel(sim.model, sim.data)  # the DCM of the angular momentum, from MuJoCo's state
            L, h = sim.data.subtree_angmom[1], g.com_pos[2]
            v = g.com_vel[:2] + np.array([L[1], -L[0]]) / (est.mass * h)
            errs["dcm"].append(np.linalg.norm(g.com_pos[:2] + v / math.sqrt(9.81 / h) - e.dcm))
    assert math.degrees(sim.torso_tilt()) < 20  # the scenario itself did not topple the robot
    return {k: np.array(v) for k, v in errs.items()}


def test_orientation_error_below_1_deg_against_mujoco(ground_truth_run):
    assert len(ground_truth_run["ori"]) > 0.9 * 10.0 * 500  # 10 s at the control rate (500 Hz or more)
    assert ground_truth_run["ori"].max() < 1.0


def test_base_velocity_rms_error_below_5_cm_per_s_against_mujoco(ground_truth_run):
    assert math.sqrt(np.mean(ground_truth_run["vel"] ** 2)) < 0.01  # measured 0.0031 m/s (500 Hz, noise on)


def test_com_error_below_1_cm_against_mujoco(ground_truth_run):
    assert ground_truth_run["com"].max() < 0.01


def test_dcm_error_below_1_cm_against_mujoco(ground_truth_run):
    assert ground_truth_run["dcm"].max() < 0.01  # measured 2.7 mm at most, rms 1.2 mm (500 Hz, noise on)


def _slide(gate: float, foot_speed: float, steps: int = 50, gain: float = 10.0) -> float:
    """A robot at rest (the IMU reads g, no rotation) whose left stance foot appears to move at
    ``foot_speed`` relative to the base (its board slides): the estimated base speed after ``steps`` ms."""
    est = make_est(slip_velocity_gate=gate, velocity_gain=gain)
    est.reset(base_rot=np.eye(3))
    est._omega_body = np.zeros(3)
    est._update_kinematics(sample(0.0))
    est.anchors["l"], est._debounced["l"] = est.state.base_pos + est._pts["l"][2], 2
    est._pts_vel["l"][2] = np.array([foot_speed, 0.0, 0.0])  # v_kin = -foot_speed
    for _ in range(steps):
        est._update_translation(0.001, G.copy())
    return float(abs(est.state.base_linvel[0]))


def test_slip_gate_bounds_the_correction_of_a_sliding_foot_and_leaves_small_innovations_alone():
    """Ungated, a sliding foot's kinematic velocity pulls the estimate at the filter rate (closed
    form v (1 - (1 - k dt)^n)); gated, each correction is at most k dt gate^2 / |innovation|."""
    k, n = 10.0, 50
    ungated = _slide(0.0, 0.5, n, k)
    assert ungated == pytest.approx(0.5 * (1.0 - (1.0 - k * 0.001) ** n), rel=1e-9)
    gated = _slide(0.15, 0.5, n, k)
    assert gated < n * k * 0.001 * 0.15 ** 2 / (0.5 - gated) + 1e-12
    assert gated < 0.2 * ungated
    # an innovation below the gate (ordinary walking) is fused exactly as without the gate
    assert _slide(0.15, 0.1, n, k) == pytest.approx(_slide(0.0, 0.1, n, k), rel=1e-12)


def _accelerating(tc: float, accel: float = 1.0, seconds: float = 8.0) -> float:
    """A level robot accelerating forward at ``accel`` with its stance leg consistent (the kinematic
    velocity a t, e.g. a robot on a cart): the tilt error of the attitude estimate at the end [deg]."""
    est = make_est(accel_compensation_tc=tc, gyro_bias_gain=0.0)  # first-order attitude dynamics
    est.reset(base_rot=np.eye(3))
    est._update_kinematics(sample(0.0))
    est.anchors["l"], est._debounced["l"] = est.state.base_pos + est._pts["l"][2], 2
    f = np.array([accel, 0.0, 9.81])  # specific force of a level body accelerating at +x
    dt = 0.001
    for k in range(int(seconds / dt)):
        s = sample(k * dt, accel=f)
        est._update_orientation(s, dt)
        est._pts_vel["l"][2] = np.array([-accel * k * dt, 0.0, 0.0])  # v_kin = +a t
        est._update_translation(dt, f)
    return math.degrees(tilt_error(est.state.base_rot, np.eye(3)))


def test_accel_compensation_keeps_the_attitude_level_while_the_body_accelerates():
    """Uncompensated, the accelerometer's direction pulls the tilt towards atan(a / g) (5.8 deg at
    1 m/s^2; 1 - e^-4 of it after 8 s at gain 0.5); with the kinematic acceleration taken out it stays level."""
    plain = _accelerating(0.0)
    assert plain == pytest.approx(math.degrees(math.atan(1.0 / 9.81)) * (1 - math.exp(-0.5 * 8.0)), rel=0.1)
    assert _accelerating(0.005) < 0.1 * plain


def test_the_gyro_bias_integral_learns_a_constant_roll_rate_bias():
    """A level robot at rest whose gyro reads a constant bias about x: the proportional correction alone leaves
    a steady tilt of about bias / k; the integral term drives the bias estimate to the true bias (its tilt
    component), so the steady tilt error goes to zero."""
    bias = np.array([0.02, 0.0, 0.0])
    errs = {}
    for gain in (0.0, 0.2):
        est = make_est(gyro_bias_gain=gain, accel_gate=20.0)
        est.reset(base_rot=np.eye(3))
        for i in range(1, 40001):  # 40 s at 1 kHz
            est.update(sample(i * 0.001, gyro=bias))
        errs[gain] = tilt_error(est.state.base_rot, np.eye(3))
        if gain > 0:
            np.testing.assert_allclose(est.gyro_bias, bias, atol=2e-4)
    k = make_est().p["orientation_gain"]
    assert errs[0.0] == pytest.approx(math.asin(bias[0] / k), rel=0.05)  # tilt = asin(b / k) without it
    assert errs[0.2] < 0.01 * errs[0.0]


def test_the_gyro_bias_is_learnt_only_while_standing_still():
    """Single stance, a moving robot or a specific force far from g: the accelerometer is no clean gravity
    reference and the bias integral is frozen; on both feet at rest it learns."""
    bias = np.array([0.02, 0.0, 0.0])
    one_foot = np.array([True, True, False, False])
    cases = {"both feet, at rest": ({}, True), "one foot": ({"contacts": one_foot}, False),
             "turning": ({"gyro": bias + np.array([0.0, 0.0, 0.5])}, False),
             "accelerating": ({"accel": G + np.array([0.0, 0.0, 1.0])}, False)}
    for name, (kw, learns) in cases.items():
        est = make_est(gyro_bias_gain=0.2, accel_gate=20.0)
        est.reset(base_rot=np.eye(3))
        kw = {"gyro": bias, **kw}
        for i in range(1, 5001):
            est.update(sample(i * 0.001, **kw))
        assert (abs(est.gyro_bias[0]) > 1e-3) == learns, (name, est.gyro_bias)
        assert (est.bias_learning_samples > 0) == learns, name


def test_the_accelerometer_gate_skips_the_correction_while_the_body_accelerates_hard():
    """|f| far from g (a hard touchdown, a push): the tilt is not pulled towards the wrong 'up'."""
    tilted = pin.rpy.rpyToMatrix(0.2, 0.0, 0.0)
    hard = np.array([0.0, 0.0, 9.81 + 6.0])  # 6 m/s^2 over g along the body z: outside a 3 m/s^2 gate
    for gate, moves in ((3.0, False), (20.0, True)):
        est = make_est(gyro_bias_gain=0.0, accel_gate=gate)
        est.reset(base_rot=tilted)
        for i in range(1, 501):
            est.update(sample(i * 0.001, accel=hard))
        change = tilt_error(est.state.base_rot, tilted)
        assert (change > 1e-3) == moves, (gate, change)


def test_the_angular_momentum_of_the_dcm_matches_mujoco():
    """The estimator's centroidal angular momentum (Pinocchio, base frame) against MuJoCo's angular momentum of
    the robot about its CoM, at random joint positions, joint velocities and base angular velocities (the base at
    the identity, so both are in the same frame)."""
    import mujoco

    est = make_est()
    sim = SimPhysics(load_node_params(SIM_NODE, SIM_PARAMS, PARAMS / "sim.yaml"))
    m, d = sim.model, sim.data
    rng = np.random.default_rng(3)
    stand = sim.robot.stand_joint_positions
    for _ in range(5):
        q = stand + rng.uniform(-0.3, 0.3, 10)
        dq, w = rng.normal(0.0, 2.0, 10), rng.normal(0.0, 1.0, 3)
        d.qpos[:] = 0.0
        d.qpos[3] = 1.0
        d.qpos[7:] = q
        d.qvel[:] = 0.0
        d.qvel[3:6], d.qvel[6:] = w, dq  # a free joint's angular velocity is in the body frame
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        est._update_kinematics(sample(0.0, q=q, dq=dq))
        L = est.angular_momentum_base(dq, w)
        np.testing.assert_allclose(L, d.subtree_angmom[1], atol=1e-9)
        assert np.linalg.norm(L) > 0.01  # a state that has angular momentum
