"""The one control tick (bruce_wbc.controller.Controller) as the graph and the in-process runner run it:
the fallback when the footstep plan stops while walking, and one command per state."""

import math

import numpy as np
import pytest

from bruce_description.joint_command import MODE_DAMPING, MODE_DIRECT_FORCE
from bruce_experiments.inproc import InprocRunner
from bruce_wbc import modes


def _walking_runner(seconds: float = 2.0) -> InprocRunner:
    r = InprocRunner()
    r.run_until(1.0)
    r.set_command(0.3, 0.0, 0.0)
    r.start_walking()
    r.run_until(1.0 + seconds)
    assert r.controller.mode == modes.WALKING and not r.log.fell
    return r


@pytest.mark.parametrize("when", ["mid-step", "just before touchdown", "at the step's planned end"])
def test_a_dead_planner_while_walking_ends_the_step_and_stands_on_both_feet(when):
    """Issue 15.10: with the plan stale the controller finishes the current step on a capture step and stands,
    instead of damping a walking robot (which falls within 0.6 s). Just before a touchdown the plan goes stale only
    after the foot has landed where the gait wanted it, with the DCM near the front edge of the feet (a walk's
    touchdown): standing there fell (2 of 12 phases at 0.3 m/s); the controller now takes capture steps of its own
    until the DCM is inside the feet. At the step's planned end the foot lands while the plan is late but not yet
    stale (plan_timeout_s): the late descent stops where the foot touched, instead of pressing on into the ground
    for the rest of plan_timeout_s (at 1 m/s that lifted the robot 6 cm off its stance leg and it fell)."""
    r = _walking_runner()
    if when == "at the step's planned end":
        plan = r.controller.plan
        r.run_until(plan.phase_start + plan.duration - 0.012)
    if when == "just before touchdown":  # 20 ms before the next touchdown of this (deterministic) run
        first = r.controller.plan.stance
        while r.controller.plan.stance == first:
            r.tick()
        t_touchdown = r.sim.time
        r = _walking_runner()
        r.run_until(t_touchdown - 0.02)
    t_dead = r.sim.time
    r.planner_tick.due = lambda t: False  # the planner dies: no plan from now on
    z0, z_max = r.sim.data.qpos[2], 0.0
    while r.sim.time < t_dead + 0.3:
        r.tick()
        z_max = max(z_max, r.sim.data.qpos[2] - z0)
    assert z_max < 0.01, f"the base rose {z_max * 100:.1f} cm"
    r.run_until(t_dead + 3.0)
    c = r.controller
    assert not r.log.fell, max(r.log.tilt)
    assert c.mode == modes.STANDING, c.reason
    assert "stale" in c.reason
    stood = next(t for t, m in r.log.modes if t > t_dead and m == modes.STANDING)
    p = r.wp
    # within the step and the capture steps the controller may add
    assert stood - t_dead < (p["plan_timeout_s"] + r.planner.p["t_max"] + p["stop_timeout_s"]
                             + p["stop_max_steps"] * p["stop_step_duration_s"])
    # standing on both feet: both in contact, the torso upright, the CoM settled
    tail = np.asarray(r.log.tilt[-250:])
    assert tail.max() < 10.0
    assert r.est.state.contact["l"] and r.est.state.contact["r"]
    assert math.hypot(*r.est.state.com_vel[0:2]) < 0.05


def test_a_walk_waits_first_plan_timeout_s_for_its_first_plan_on_both_feet_then_stands():
    """A separate planner process learns of WALKING from the controller's status and needs a few tens of ms of the
    robot's time to send its first plan (more on a loaded machine): not a fault. The robot stands on both feet
    meanwhile; without any plan it goes back to STANDING after first_plan_timeout_s, upright."""
    r = InprocRunner()
    r.run_until(1.0)
    r.planner_tick.due = lambda t: False  # no planner at all
    r.start_walking()
    p, c = r.wp, r.controller
    r.run_until(1.0 + p["plan_timeout_s"] * 2)
    assert c.mode == modes.WALKING  # waiting for the first plan, past the running walk's plan timeout
    r.run_until(1.0 + p["first_plan_timeout_s"] + 0.5)
    assert c.mode == modes.STANDING and "stale" in c.reason, c.reason
    assert not r.log.fell and max(r.log.tilt) < 5.0


def test_a_step_that_cannot_end_without_the_planner_faults_and_damps():
    """If the swing foot never touches down after the plan stopped, the controller does not wait forever."""
    r = _walking_runner()
    t_dead = r.sim.time
    r.planner_tick.due = lambda t: False
    c = r.controller
    c._fallback_touchdown = lambda s, t: False  # the swing foot never reports contact
    while r.sim.time < t_dead + 1.0 and c.mode == modes.WALKING:
        r.tick()
    assert c.mode == modes.FAULT, c.reason
    assert "did not end" in c.reason
    assert r.sim.command.mode == MODE_DAMPING


def test_one_command_per_state_stamped_with_its_time():
    r = InprocRunner()
    c = r.controller
    seen = []
    orig = c.tick

    def tick(s):
        out = orig(s)
        seen.append((s.time, out.command.stamp, out.command.mode))
        return out

    c.tick = tick
    r.run_until(0.5)
    assert len(seen) == r.ticks
    assert all(t == stamp for t, stamp, _m in seen)
    assert seen[-1][2] == MODE_DIRECT_FORCE


def test_a_failed_qp_holds_the_last_torques_then_faults_after_qp_fail_ticks():
    from bruce_common.qp import QPResult

    r = InprocRunner()
    r.run_until(1.0)  # standing
    c = r.controller
    assert c.mode == modes.STANDING
    held = r.sim.command.tau_ff.copy()
    real = c.core.backend.solve
    c.core.backend.solve = lambda *a, **k: QPResult(None, -3, 1.0)  # the solver fails from now on
    n = r.wp["qp_fail_ticks"]
    for _ in range(n):
        r.tick()
        assert c.mode == modes.STANDING  # within the allowance: ...
        np.testing.assert_array_equal(r.sim.command.tau_ff, held)  # ... the last good torques are held
    r.tick()
    assert c.mode == modes.FAULT and "QP failed" in c.reason
    assert r.sim.command.mode == MODE_DAMPING
    c.core.backend.solve = real


@pytest.mark.parametrize("reference", ["rest", "measured", "plan"])
def test_walking_damps_the_stance_joints_around_rest_or_their_velocity_and_the_swing_leg_around_its_ik(reference):
    """While walking the swing leg is damped around its IK velocity (eq. 15); the stance joints around rest (the
    default: a drag on the walk that also resists pushes), their measured velocity (no drag on the body moving
    over the stance foot) or the joint velocities that carry the base at the planned velocity
    (stance_damping_reference; the kinematics are tested in test_leg_ik)."""
    from bruce_wbc.controller import LEGS

    r = InprocRunner(wbc_overrides={"stance_damping_reference": reference})
    r.run_until(1.0)
    r.set_command(0.3, 0.0, 0.0)
    r.start_walking()
    r.run_until(2.0)
    c = r.controller
    seen = []
    orig = c.tick

    def tick(s):
        out = orig(s)
        if c.swing_cmd is not None:
            seen.append((np.array(s.dq), out.command, c.swing_cmd, c.stance_dq_ref))
        return out

    c.tick = tick
    r.run_until(r.sim.time + 0.5)
    assert len(seen) > 100 and not r.log.fell
    moving = 0
    for dq, cmd, (side, _q_leg, dq_leg), stance_ref in seen:
        stance_side = "l" if side == "r" else "r"
        stance = LEGS[stance_side]
        if reference == "plan":
            assert stance_ref[0] == stance_side
            np.testing.assert_allclose(cmd.dq_ref[stance], stance_ref[1], atol=1e-12)
            assert np.abs(stance_ref[1]).max() > 0.1  # the base is carried forward at about 0.3 m/s
        else:
            np.testing.assert_allclose(cmd.dq_ref[stance], dq[stance] if reference == "measured" else 0.0,
                                       atol=1e-12)
        np.testing.assert_allclose(cmd.dq_ref[LEGS[side]], dq_leg, atol=1e-12)
        moving += float(np.abs(dq[stance]).max()) > 0.1
    assert moving > 0.5 * len(seen)  # the stance joints do move: the two references differ


@pytest.mark.parametrize("bad", ["NaN joint position", "inf base velocity", "five joints", "2-vector base"])
def test_a_valid_state_with_nan_or_the_wrong_sizes_faults_to_damping_and_never_commands_a_nan(bad):
    """A state estimate marked valid but carrying a NaN or inf, or arrays of other sizes than the model's (a broken
    estimator, a foreign /robot_state publisher), is not acted on: FAULT at once, a finite damping command,
    counted. Before, a NaN joint position went into the command's q_ref and a short array raised in the tick."""
    import dataclasses

    r = InprocRunner()
    r.run_until(1.0)
    c = r.controller
    assert c.mode == modes.STANDING
    s = dataclasses.replace(r.est.state)  # a copy: the estimator's own stays as it was
    if bad == "NaN joint position":
        s.q = s.q.copy()
        s.q[3] = math.nan
    elif bad == "inf base velocity":
        s.base_linvel = np.array([0.0, math.inf, 0.0])
    elif bad == "five joints":
        s.q = s.q[:5].copy()
    else:
        s.base_pos = s.base_pos[:2].copy()
    s.time += 0.002
    out = c.tick(s)
    assert c.mode == modes.FAULT and "NaN/inf or the wrong sizes" in c.reason
    assert out.command.mode == MODE_DAMPING
    for a in (out.command.q_ref, out.command.dq_ref, out.command.tau_ff, out.command.kp, out.command.kd):
        assert np.all(np.isfinite(a))
    assert c.rejected_states == 1


@pytest.mark.parametrize("bad", ["NaN foothold", "no foothold", "zero duration", "NaN rate"])
def test_a_usable_plan_with_nan_or_no_foothold_is_not_followed(bad):
    """A plan marked valid but with a NaN, no foothold or a non-positive duration (a broken or foreign
    /footstep_plan publisher) is counted and not followed: the walk goes on on the last sound plan (which goes
    stale if no other comes). Before, a NaN foothold went into the swing target and the command, and a plan
    without footholds raised in the tick."""
    import dataclasses

    r = _walking_runner(1.0)
    c = r.controller
    good = c.plan
    over = {"NaN foothold": {"footholds": np.array([[math.nan, 0.0, 0.0]])},
            "no foothold": {"footholds": np.zeros((0, 3))}, "zero duration": {"duration": 0.0},
            "NaN rate": {"omega": math.nan}}[bad]
    c.set_plan(dataclasses.replace(good, **over), r.sim.time)
    assert c.plan is good and c.rejected_plans == 1
    s = dataclasses.replace(r.est.state, time=r.est.state.time + 0.002)
    out = c.tick(s)
    assert c.mode == modes.WALKING
    for a in (out.command.q_ref, out.command.dq_ref, out.command.tau_ff):
        assert np.all(np.isfinite(a))
