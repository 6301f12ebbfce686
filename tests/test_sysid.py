"""System identification (paper III.D, eq. 1): regressor, excitation, estimation, outputs."""

import numpy as np
import pytest

from bruce_description import model as desc
from bruce_experiments import sysid_demo
from bruce_sysid import core, floating


@pytest.fixture(scope="module")
def robot():
    return core.HungRobot()


def test_regressor_times_nominal_parameters_is_rnea(robot):
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = robot.q_stand + rng.normal(0, 0.3, robot.n)
        dq, ddq = rng.normal(size=robot.n), rng.normal(size=robot.n)
        tau = robot.regressor(q, dq, ddq) @ robot.psi0 + robot.armature * ddq
        assert np.allclose(tau, robot.rnea(q, dq, ddq), atol=1e-12)


def test_nominal_links_have_positive_definite_pseudo_inertia(robot):
    for i in range(robot.n):
        assert np.linalg.eigvalsh(core.pseudo_inertia(robot.psi0[10 * i:10 * i + 10])).min() > 0


def test_fourier_excitation_derivatives_and_start(robot):
    exc = core.FourierExcitation(robot.q_stand, period=4.0, harmonics=5)
    exc.set_vector(np.random.default_rng(1).normal(size=exc.coef.size) * 0.1)
    q, dq, ddq = exc.evaluate(np.array([0.0, 1.3, 1.3 + 1e-6, 4.0]))
    assert np.allclose(q[0], robot.q_stand) and np.allclose(q[3], robot.q_stand)  # periodic, starts at q0
    assert np.allclose((q[2] - q[1]) / 1e-6, dq[1], atol=1e-4)
    assert np.allclose((dq[2] - dq[1]) / 1e-6, ddq[1], atol=1e-3)


@pytest.fixture(scope="module")
def pipeline_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sysid")
    return out, sysid_demo.run(out, duration=15.0, period=4.0, iters=8, seed=0, quiet=True, floating_duration=20.0)


def test_optimised_excitation_is_much_better_conditioned(pipeline_run):
    _out, r = pipeline_run
    e = r["excitation"]
    assert e["condition_optimised"] < e["condition_random"] / 5.0, e


def test_identification_reaches_the_noise_floor_and_moves_towards_the_truth(pipeline_run):
    _out, r = pipeline_run
    assert r["heldout_rmse_identified"] < 1.3 * r["heldout_rmse_true"]  # the noise floor
    assert r["heldout_rmse_identified"] < 0.5 * r["heldout_rmse_nominal"]
    assert r["param_error_identifiable_identified"] < 0.3 * r["param_error_identifiable_nominal"]
    assert r["mass_error_sum_identified"] < r["mass_error_sum_nominal"]
    assert r["physically_consistent"] and r["min_pseudo_inertia_eig"] > 0


def test_identified_model_file_loads_with_the_identified_inertias(pipeline_run, robot):
    out, r = pipeline_run
    ident = desc.model_from_param(r["model_file"])
    hung = core.HungRobot(ident)
    ref = core.HungRobot()
    assert hung.link_names == ref.link_names
    # the identified leg parameters are what the loaded model carries
    import json

    json.loads((out / "sysid.json").read_text())
    legs = [row for row in r["links"] if row["link"] != desc.BASE_BODY]
    assert np.allclose(hung.psi0[0::10], [row["mass_identified"] for row in legs], rtol=1e-5)  # MJCF: 6 digits
    # ... and the torso the floating-base stage identified
    torso = floating.FloatingRobot(ident).psi0[0]
    assert torso == pytest.approx(r["floating"]["torso_mass"]["identified"], rel=1e-5)
    # the true robot file carries the true (scaled) masses
    true = core.HungRobot(desc.model_from_param(r["true_model_file"]))
    assert np.allclose(true.psi0[0::10], [row["mass_true"] for row in legs], rtol=1e-5)
    assert floating.FloatingRobot(desc.model_from_param(r["true_model_file"])).psi0[0] == pytest.approx(
        r["floating"]["torso_mass"]["true"], rel=1e-5)


# --- floating base -------------------------------------------------------------------------------------
def test_contact_projection_annihilates_every_contact_force():
    """P J_c^T = 0 and P P^T = 1 for any stance (one or two feet, toe, heel or both), with the contact
    points' Jacobians taken independently, by finite differences of their world positions."""
    import pinocchio as pin

    fr = floating.FloatingRobot()
    rng = np.random.default_rng(3)
    data = fr.model.createData()

    def points(q, ids):
        pin.framesForwardKinematics(fr.model, data, q)
        return np.concatenate([data.oMf[f].translation for f in ids])

    eps = 1e-7
    for contacts in ([1, 1, 0, 0], [0, 0, 1, 1], [1, 1, 1, 1], [1, 0, 0, 1], [0, 1, 0, 0]):
        q = desc.mj_to_pin_q(fr.robot.stand_qpos)
        q[7:] += rng.normal(0, 0.2, 10)
        ids = [f for f, c in zip(fr.point_ids, contacts) if c]
        x0 = points(q, ids)
        jc = np.column_stack([(points(pin.integrate(fr.model, q, eps * e), ids) - x0) / eps for e in np.eye(fr.nv)])
        p = fr.projector(q, np.array(contacts, dtype=bool))
        assert np.abs(p @ jc.T).max() < 1e-5
        assert np.allclose(p @ p.T, np.eye(p.shape[0]), atol=1e-10)
        assert p.shape[0] == fr.nv - np.linalg.matrix_rank(jc, tol=1e-4)  # a line foot: rank 5, not 6


def test_nominal_model_explains_noise_free_walking_without_contact_forces():
    """The nominal robot walking in MuJoCo: the projected equations P (Y psi0 + A a - S^T tau) hold to a
    few per cent of the signal (the residual is filtering and the contact spheres' rolling), which a
    20 % torso error exceeds several times (see the pipeline's held-out figures)."""
    rec = sysid_demo.simulate_walking(str(desc.MJCF_PATH), duration=6.0, noise=False)
    fr = floating.FloatingRobot()
    data = floating.prepare(rec, decimate=2)
    y_mat, y, _d = fr.projected(*data)
    assert len(data[0]) > 100
    assert np.sqrt(np.mean((y_mat @ fr.psi0 - y) ** 2)) < 0.05 * np.sqrt(np.mean(y ** 2))


def test_floating_stage_identifies_the_torso_the_hung_robot_hides(pipeline_run):
    _out, r = pipeline_run
    f = r["floating"]
    tm = f["torso_mass"]
    assert abs(tm["identified"] - tm["true"]) < 0.3 * abs(tm["nominal"] - tm["true"])
    total = f["total_mass"]
    assert abs(total["identified"] - total["true"]) < 0.3 * abs(total["nominal"] - total["true"])
    rmse = f["projected_heldout_rmse"]
    assert rmse["identified"] < 1.3 * rmse["true"] and rmse["identified"] < 0.5 * rmse["nominal"]
    assert r["heldout_rmse_identified_whole"] < 1.5 * r["heldout_rmse_true"]  # the legs stay at the floor
    assert f["min_pseudo_inertia_eig"] > 0 and r["physically_consistent"]


def test_identified_model_holds_the_true_robot_better_than_the_nominal(pipeline_run):
    """Closing the loop (eq. 1's purpose) where the outcome is decided by physics, not by rounding: the true
    robot (torso +20 %, legs +-10 %) standing under the controllers on each model. The mass the nominal
    model lacks sags the CoM until the height task makes it up; the identified model removes most of that.
    Measured (in-process, 500 Hz): CoM height error nominal 5.28 mm, identified 0.43 mm, true model 0.13 mm,
    the same to 1e-11 under the native (AVX-512) and the Haswell OpenBLAS kernels. The paper's push walk on
    the true robot is kept as a no-fall check: its velocity error is chaotic (it moves with the seed and the
    BLAS kernel by as much as the model changes it; `bruce sysid run --walk` reports it over three seeds)."""
    _out, r = pipeline_run
    st = r["standing_comparison"]
    nominal, ident, true = (st[k]["com_height_error_mm"] for k in ("nominal_model", "identified_model", "true_model"))
    assert nominal > 3.0, st  # the model error is visible at all
    assert abs(ident) < 0.25 * abs(nominal), st
    assert abs(ident - true) < 1.0, st
    assert not any(v["fell"] for v in st.values()), st
    walk = sysid_demo.compare_walking(r["true_model_file"], r["model_file"], include_true=False)
    assert not walk["identified_model"]["fell"] and not walk["nominal_model"]["fell"], walk
