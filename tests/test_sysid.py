"""System identification (paper III.D, eq. 1): regressor, excitation, estimation, outputs."""

import numpy as np
import pytest

from bruce_description import model as desc
from bruce_sysid import core, pipeline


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
    return out, pipeline.run(out, duration=15.0, period=4.0, iters=8, seed=0, quiet=True)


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
    masses = [row["mass_identified"] for row in r["links"]]
    assert np.allclose(hung.psi0[0::10], masses, rtol=1e-5)  # MJCF keeps 6 significant digits
    # the true robot file carries the true (scaled) masses
    true = core.HungRobot(desc.model_from_param(r["true_model_file"]))
    assert np.allclose(true.psi0[0::10], [row["mass_true"] for row in r["links"]], rtol=1e-5)
