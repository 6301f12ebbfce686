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


def test_a_late_contact_stops_the_descent_where_the_foot_touched():
    """Past T* the reference descends to find the ground; once the foot's contact sensor reports it, the reference
    holds the touched height at rest (a touchdown the planner has not acknowledged yet must not press the foot on
    into the ground: the stance leg would lift the robot)."""
    s = make()
    s.start(1.0, np.array([0.0, 0.07, 0.0]))
    s.update_plan(1.0, (0.1, 0.08), 1.22, 0.0)
    s.touch(1.20, -0.001)  # before T*: the planner decides, the descent is unchanged
    assert s.evaluate(1.25)[0][2] == pytest.approx(-0.002 - 0.2 * 0.03)
    s.touch(1.25, -0.007)  # past T*, the ankle touched at -7 mm
    for t in (1.25, 1.30, 1.50):
        p, v, a = s.evaluate(t)
        assert p[2] == pytest.approx(-0.007) and v[2] == 0.0 and a[2] == 0.0
    s.touch(1.30, -0.003)  # the first touch holds: a bounce does not move it
    assert s.evaluate(1.40)[0][2] == pytest.approx(-0.007)
    np.testing.assert_allclose(s.evaluate(1.40)[0][0:2], (0.1, 0.08), atol=1e-9)  # horizontally on the foothold


def test_a_new_swing_forgets_the_touch():
    s = make()
    s.start(1.0, np.array([0.0, 0.07, 0.0]))
    s.update_plan(1.0, (0.1, 0.08), 1.22, 0.0)
    s.touch(1.25, -0.007)
    s.start(1.3, np.array([0.1, 0.08, -0.007]))
    s.update_plan(1.3, (0.2, 0.08), 1.52, 0.0)
    assert s.evaluate(1.57)[0][2] == pytest.approx(-0.002 - 0.2 * 0.05)  # descends again past the new T*


def test_the_late_descent_speeds_up_from_the_landing_speed_continuously():
    """Past T* the reference velocity is continuous: from the landing speed it speeds up at late_descent_accel to
    late_descent_speed (a step in the reference velocity kicks a foot that is a few ms late into the ground and
    bounces it), and the height is the integral of that velocity."""
    s = SwingTrajectory(apex_height=0.035, apex_time=0.09, landing_offset=0.0, late_descent_speed=1.0,
                        landing_speed=0.25, late_descent_accel=20.0)
    s.start(1.0, np.array([0.0, 0.07, 0.0]))
    s.update_plan(1.0, (0.1, 0.08), 1.22, 0.0)
    ts = np.linspace(1.22 - 1e-3, 1.32, 2001)
    z = np.array([s.evaluate(t)[0][2] for t in ts])
    vz = np.array([s.evaluate(t)[1][2] for t in ts])
    assert np.max(np.abs(np.diff(vz))) < 20.0 * (ts[1] - ts[0]) * 1.01  # no jump in the velocity
    np.testing.assert_allclose(np.diff(z) / np.diff(ts), 0.5 * (vz[1:] + vz[:-1]), atol=1e-3)
    t_ramp = (1.0 - 0.25) / 20.0
    assert s.evaluate(1.22 + 0.5 * t_ramp)[1][2] == pytest.approx(-(0.25 + 20.0 * 0.5 * t_ramp))
    assert s.evaluate(1.22 + t_ramp + 0.01)[1][2] == pytest.approx(-1.0)
    # a 2 cm step down is found in 34 ms, against 80 ms at the landing speed
    t_found = ts[np.argmax(z < -0.02)] - 1.22
    assert 0.030 < t_found < 0.038


def test_the_foot_yaw_goes_from_its_lift_off_yaw_at_rest_to_the_landing_yaw_at_rest_continuously():
    """The yaw channel: from the foot's own yaw at lift-off (at rest) to the landing yaw at T* (at rest), continuous
    up to the acceleration when the landing yaw or T* changes, the target taken within half a turn of the reference
    (a yaw across +-pi turns the short way), held after T*."""
    s = make()
    s.start(0.0, np.array([0.0, 0.07, 0.0]), yaw=3.0)
    s.update_plan(0.0, (0.1, 0.08), 0.22, 0.0, target_yaw=3.2 - 2 * np.pi)  # 0.2 rad on, across pi
    y, r, a = s.evaluate_yaw(0.0)
    assert (y, r, a) == pytest.approx((3.0, 0.0, 0.0), abs=1e-12)
    assert s.evaluate_yaw(0.11)[0] == pytest.approx(3.1, abs=1e-9)  # a quintic's midpoint: halfway
    for t, target, t_end in ((0.05, 3.25, 0.20), (0.12, 3.1, 0.25)):
        before = s.evaluate_yaw(t)
        s.update_plan(t, (0.1, 0.08), t_end, 0.0, target_yaw=target)
        assert s.evaluate_yaw(t) == pytest.approx(before, abs=1e-9)
    assert s.evaluate_yaw(0.25) == pytest.approx((3.1, 0.0, 0.0), abs=1e-9)
    assert s.evaluate_yaw(0.3) == pytest.approx((3.1, 0.0, 0.0), abs=1e-12)
    coeffs = s._yaw
    s.update_plan(0.2, (0.1, 0.08), 0.25, 0.0, target_yaw=3.1)
    assert s._yaw is coeffs  # unchanged: not regenerated


def test_without_a_yaw_channel_the_swing_has_no_yaw_reference():
    s = make()
    s.start(0.0, np.array([0.0, 0.07, 0.0]))
    s.update_plan(0.0, (0.1, 0.08), 0.22, 0.0, target_yaw=0.3)
    assert s.evaluate_yaw(0.1) is None
