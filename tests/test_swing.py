"""Swing trajectories (eq. 14): boundary conditions, continuity on regeneration, apex, late descent."""

import numpy as np
import pytest

from bruce_wbc.swing import SwingTrajectory, eval_quintic, quintic


def test_quintic_meets_its_six_boundary_conditions():
    c = quintic([0.1, -0.2], [0.5, 0.0], [1.0, -2.0], [0.3, 0.1], [0.0, 0.2], [0.0, 0.5], 0.2)
    p, v, a = eval_quintic(c, 0.0)
    np.testing.assert_allclose((p, v, a), ([0.1, -0.2], [0.5, 0.0], [1.0, -2.0]), atol=1e-12)
    p, v, a = eval_quintic(c, 0.2)
    np.testing.assert_allclose((p, v, a), ([0.3, 0.1], [0.0, 0.2], [0.0, 0.5]), atol=1e-9)


def make():
    return SwingTrajectory(apex_height=0.035, apex_time=0.09, landing_offset=-0.002, late_descent_speed=0.2)


def test_swing_reaches_apex_then_lands_on_the_foothold_at_t_end():
    s = make()
    s.start(1.0, np.array([0.0, 0.07, 0.0]))
    s.update_plan(1.0, (0.1, 0.08), 1.22, 0.0)
    p, v, _ = s.evaluate(1.09)
    assert p[2] == pytest.approx(0.035, abs=1e-9) and v[2] == pytest.approx(0.0, abs=1e-9)
    p, v, a = s.evaluate(1.22)
    np.testing.assert_allclose(p, [0.1, 0.08, -0.002], atol=1e-9)
    np.testing.assert_allclose(v, 0.0, atol=1e-9)
    p, v, _ = s.evaluate(1.27)  # late contact: keeps descending
    assert p[2] == pytest.approx(-0.002 - 0.2 * 0.05) and v[2] == pytest.approx(-0.2)


def test_regeneration_keeps_position_velocity_and_acceleration_continuous():
    s = make()
    s.start(0.0, np.array([0.0, 0.07, 0.0]))
    s.update_plan(0.0, (0.1, 0.08), 0.22, 0.0)
    for t, target, t_end in ((0.05, (0.15, 0.10), 0.20), (0.12, (0.18, 0.05), 0.25)):
        before = s.evaluate(t)
        s.update_plan(t, target, t_end, 0.0)
        after = s.evaluate(t)
        for b, a in zip(before, after):
            np.testing.assert_allclose(a, b, atol=1e-9)
    np.testing.assert_allclose(s.evaluate(0.25)[0][0:2], (0.18, 0.05), atol=1e-9)


def test_unchanged_plan_does_not_regenerate():
    s = make()
    s.start(0.0, np.array([0.0, 0.07, 0.0]))
    s.update_plan(0.0, (0.1, 0.08), 0.22, 0.0)
    coeffs = s._xy
    s.update_plan(0.1, (0.1, 0.08), 0.22, 0.0)
    assert s._xy is coeffs


def test_a_landing_speed_reaches_the_landing_height_at_t_end_moving_down_and_keeps_moving():
    """The descent crosses the landing height at T* at the landing speed (a ground a few mm off changes the contact
    time by mm / speed, not by the tens of ms a descent ending at rest creeps over them), then keeps that speed."""
    s = SwingTrajectory(apex_height=0.035, apex_time=0.09, landing_offset=0.0, late_descent_speed=0.2,
                        landing_speed=0.25)
    s.start(1.0, np.array([0.0, 0.07, 0.0]))
    s.update_plan(1.0, (0.1, 0.08), 1.22, 0.0)
    p, v, _ = s.evaluate(1.22)
    assert p[2] == pytest.approx(0.0, abs=1e-9) and v[2] == pytest.approx(-0.25, abs=1e-9)
    p_late, v_late, _ = s.evaluate(1.24)
    assert v_late[2] == pytest.approx(-0.25) and p_late[2] == pytest.approx(-0.25 * 0.02)  # no slower than it came
    # the last 3 mm before the landing height take about 3 mm / 0.25 m/s, against tens of ms from rest
    at_rest = make()
    at_rest.start(1.0, np.array([0.0, 0.07, 0.0]))
    at_rest.update_plan(1.0, (0.1, 0.08), 1.22, 0.0)
    ts = np.arange(1.10, 1.22, 1e-4)

    def last_3mm(traj, land):
        z = np.array([traj.evaluate(t)[0][2] for t in ts])
        return 1.22 - ts[np.argmax(z < land + 0.003)]
    assert last_3mm(s, 0.0) < 0.015 and last_3mm(at_rest, -0.002) > 0.025
