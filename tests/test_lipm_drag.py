"""The planner's LIPM with the stance joints' drag (bruce_common.lipm, lipm_drag): its divergent component against
an integration of c'' = omega^2 (c - p) - beta c', the frames, and the drag against the model it comes from."""

import math
import sys

import numpy as np
import pytest

from bruce_common.lipm import DragLipm, divergence_rate

from .conftest import ROOT

OMEGA = math.sqrt(9.81 / 0.36)


def _integrate(c0, v0, p, beta, t_end, dt=1e-4):
    """RK4 of c'' = omega^2 (c - p) - beta c' (one axis)."""

    def f(x):
        return np.array([x[1], OMEGA ** 2 * (x[0] - p) - beta * x[1]])

    x = np.array([c0, v0], dtype=float)
    for _ in range(round(t_end / dt)):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@pytest.mark.parametrize("beta", [0.0, 0.7, 2.0])
def test_the_dcm_of_the_damped_pendulum_diverges_at_its_rate_alone(beta):
    lam = divergence_rate(OMEGA, beta)
    assert lam * (lam + beta) == pytest.approx(OMEGA ** 2, rel=1e-12)
    p, c0, v0, t = 0.01, 0.03, -0.25, 0.3
    c, v = _integrate(c0, v0, p, beta, t)
    xi0, xi = c0 + v0 / (lam + beta), c + v / (lam + beta)
    assert xi - p == pytest.approx((xi0 - p) * math.exp(lam * t), abs=1e-9)
    # the convergent part decays: a state on xi = p comes to rest over the pivot
    c, v = _integrate(c0, (p - c0) * (lam + beta), p, beta, 3.0)
    assert abs(c - p) < 1e-4 and abs(v) < 1e-3


def test_no_drag_is_the_papers_lipm_to_the_bit():
    m = DragLipm((0.0, 0.0))
    xi = np.array([0.1234567, -0.0456789])
    assert m.rate(OMEGA) == OMEGA and m.omega(OMEGA) == OMEGA
    assert np.array_equal(m.dcm(np.array([0.1, -0.05, 0.4]), xi, OMEGA, 0.7), xi)


@pytest.mark.parametrize("heading", [0.0, 0.9, -2.5])
def test_the_drag_scales_the_velocity_part_along_and_across_the_heading(heading):
    beta = (0.7, 0.553)
    m = DragLipm(beta)
    assert m.omega(m.rate(OMEGA)) == pytest.approx(OMEGA, rel=1e-12)
    ch, sh = math.cos(heading), math.sin(heading)
    com = np.array([0.2, -0.1])
    for axis, (ex, ey) in enumerate(((ch, sh), (-sh, ch))):  # a CoM velocity along, then across the heading
        v = 0.3 * np.array([ex, ey])
        xi = m.dcm(com, com + v / OMEGA, OMEGA, heading)
        k = divergence_rate(OMEGA, beta[axis]) + beta[axis]
        np.testing.assert_allclose(xi, com + v / k, atol=1e-12)


MODEL_DRAG = [0.70, 0.553]  # scripts/stance_drag.py at the default joint_kd 0.2 (lipm_drag's description)


def test_the_drag_is_the_stance_joints_damping_of_the_model():
    """What scripts/stance_drag.py computes from joint_kd and the model at the stand posture is the value lipm_drag's
    description gives: change joint_kd (or the model) and this says that the value has to follow."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        from stance_drag import stance_drag
    finally:
        sys.path.pop(0)
    r = stance_drag(ROOT / "params")
    assert r["legs"]["l"]["beta_per_s"] == pytest.approx(r["legs"]["r"]["beta_per_s"], abs=1e-3)  # mirror images
    assert r["lipm_drag"] == pytest.approx(MODEL_DRAG, abs=0.005)


def test_with_the_drag_and_the_pivot_in_the_model_the_walk_is_on_the_plan_uncalibrated():
    """In-process, vel_scale 1 and no offset: the paper's LIPM walks 0.3 m/s planned at about 0.307 but -0.3 at -0.211,
    0.2 sideways at 0.163, and drifts 0.04 m/s forward at zero; with the drag (and the pivot where the WBC's CoP sits)
    the planner's model is the robot's: forward and sideways within 10 %, backward 15 %, no drift."""
    from bruce_experiments.scenario import Scenario, metrics, run_inproc

    model = {"lipm_drag": MODEL_DRAG, "foothold_cop_offset": 0.012}
    uncal = {**model, "vel_scale": [1.0, 1.0, 1.0], "vel_offset": [0.0, 0.0, 0.0]}
    walked = {}
    for cmd in ((0.0, 0.0), (0.3, 0.0), (-0.3, 0.0), (0.0, 0.2)):
        sc = Scenario(duration=6.0, commands=[(0.0, *cmd, 0.0)], seed=0)
        m = metrics(sc, run_inproc(sc, wbc_overrides=model, planner_overrides=uncal))
        assert not m["fell"], cmd
        walked[cmd] = m["mean_velocity"][:2]
    assert abs(walked[(0.0, 0.0)][0]) < 0.02, walked
    assert walked[(0.3, 0.0)][0] == pytest.approx(0.3, rel=0.1), walked  # the 0.27-0.33
    assert walked[(-0.3, 0.0)][0] == pytest.approx(-0.3, rel=0.15), walked  # -0.34: backward 13 % fast
    assert walked[(0.0, 0.2)][1] == pytest.approx(0.2, rel=0.1), walked
