"""bruce_planner core: the DCM step QP (eq. 5) on analytic cases, the gait phase, /cmd_vel filtering."""

import math

import numpy as np
import pytest

from bruce_common.params import load_node_params
from bruce_common.qp import SOLVED
from bruce_planner.config import NODE_NAME, PLANNER_PARAMS
from bruce_planner.core import (
    LEFT,
    RIGHT,
    CommandFilter,
    DcmStepQP,
    FootstepPlanner,
    StepQPInput,
    nominal_pattern,
    rot2,
)
from bruce_planner.lipm import LipmWalker

from .conftest import PARAMS

OMEGA = math.sqrt(9.81 / 0.33)
COMMANDS = [(0.0, 0.0, 0.0), (0.3, 0.0, 0.0), (-0.2, 0.0, 0.0), (0.0, 0.15, 0.0), (0.2, -0.1, 0.0),
            (0.0, 0.0, 0.8), (0.25, 0.05, -0.6)]


def params(**over):
    return load_node_params(NODE_NAME, PLANNER_PARAMS, PARAMS / "planner.yaml", over)


def nominal_state(p, cmd, stance=RIGHT, heading=0.4, t0=0.06, p0=(0.1, -0.2)):
    """Measured DCM exactly on the nominal pattern, and the nominal footholds/offsets."""
    p0 = np.array(p0)
    T = p["t_nom"]
    feet, offsets, prev = [], [], p0
    for k in range(1, p["n_steps"] + 1):
        left = (stance == RIGHT) if k % 2 else (stance == LEFT)
        R = rot2(heading + k * cmd[2] * T)
        l_nom, b_nom = nominal_pattern(cmd[0], cmd[1], OMEGA, T, p["step_width"], left, cmd[2])
        prev = prev + R @ l_nom
        feet.append(prev)
        offsets.append(R @ b_nom)
    xi1 = feet[0] + offsets[0]
    xi = p0 + (xi1 - p0) * math.exp(-OMEGA * (T - t0))
    return StepQPInput(xi, p0, t0, OMEGA, stance, heading, np.array(cmd)), np.array(feet), np.array(offsets)


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
@pytest.mark.parametrize("cmd", COMMANDS)
@pytest.mark.parametrize("stance", [LEFT, RIGHT])
def test_nominal_state_gives_the_nominal_steps_and_timing(solver, cmd, stance):
    p = params(solver=solver, osqp_eps=1e-9)
    qp = DcmStepQP(p)
    q, feet, offsets = nominal_state(p, cmd, stance)
    out = qp.update_and_solve(q)
    assert out.status == SOLVED
    np.testing.assert_allclose(out.footholds, feet, atol=1e-6)
    np.testing.assert_allclose(out.offsets, offsets, atol=1e-6)
    assert out.duration == pytest.approx(p["t_nom"], abs=1e-6)


@pytest.mark.parametrize("stance", [LEFT, RIGHT])
def test_straight_walk_closed_form_lipm_gait_is_the_qps_solution(stance):
    """The periodic LIPM gait written down here from the DCM formulas alone (no nominal_pattern).

    On stance foot p the DCM obeys xi' = omega (xi - p), so xi(t) = p + (xi(0) - p) e^(omega t) (eq. 4).
    With b_k = xi_k - p_k the offset at the end of step k and l_k = p_k - p_(k-1), one step of duration T
    (E = e^(omega T)) gives b_k = E b_(k-1) - l_k. Walking straight at v with step width W:
    sagittally l = v T every step and b_k = b_(k-1), so b_x = v T / (E - 1); laterally l_k = s_k W
    (s = +1 for a left step, -1 for a right one) and b_k = -b_(k-1), so b_y,k = -s_k W / (E + 1)
    (the DCM lands inside the new foot). The QP's cost is zero there and its Hessian positive definite,
    so the measured DCM on this gait must give back exactly these steps and T = T_nom."""
    c_z, v, t0 = 0.33, 0.25, 0.06
    omega = math.sqrt(9.81 / c_z)
    p = params(solver="daqp")
    T, W, N = p["t_nom"], p["step_width"], p["n_steps"]
    E = math.exp(omega * T)
    s1 = 1.0 if stance == RIGHT else -1.0  # standing on the right foot, the first step is a left one
    s = [s1 * (-1.0) ** (k + 1) for k in range(N + 1)]  # s[k] of step k; step 0 landed on p0
    p0 = np.array([0.1, -0.2])
    b = np.array([[v * T / (E - 1.0), -s[k] * W / (E + 1.0)] for k in range(N + 1)])  # b[0]: on p0
    feet = np.array([p0 + [k * v * T, s1 * W * (k % 2)] for k in range(N + 1)])  # feet[0] = p0
    xi = p0 + b[0] * math.exp(omega * t0)  # the DCM t0 into the current step
    for k in range(1, N + 1):  # the closed form is the LIPM's fixed point (checks the derivation, not the planner)
        xi_end = feet[k - 1] + b[k - 1] * E
        np.testing.assert_allclose(xi_end - feet[k], b[k], atol=1e-12)
    np.testing.assert_allclose(p0 + (xi - p0) * math.exp(omega * (T - t0)), feet[1] + b[1], atol=1e-12)
    out = DcmStepQP(p).update_and_solve(StepQPInput(xi, p0, t0, omega, stance, 0.0, np.array([v, 0.0, 0.0])))
    assert out.status == SOLVED
    np.testing.assert_allclose(out.footholds, feet[1:], atol=1e-9)
    np.testing.assert_allclose(out.offsets, b[1:], atol=1e-9)
    assert out.duration == pytest.approx(T, abs=1e-9)


def check_constraints(qp, out, tol=1e-7):
    x = np.asarray(out.x)
    ax = qp.A @ x
    eq = qp.lo == qp.hi
    assert np.abs(ax[eq] - qp.lo[eq]).max() < tol  # (5b), (5c)
    assert np.all(ax[~eq] >= qp.lo[~eq] - tol) and np.all(ax[~eq] <= qp.hi[~eq] + tol)  # (5d), (5e)


@pytest.mark.parametrize("direction", [(1, 0), (-1, 0), (0, 1), (0, -1)])
def test_dcm_jump_adapts_location_and_timing_within_bounds_and_solvers_agree(direction):
    p = params()
    q, feet, _ = nominal_state(p, (0.2, 0.0, 0.0), heading=0.0)
    jump = 0.04 * np.array(direction, dtype=float)
    q.xi = q.xi + jump
    solutions = {}
    for solver in ("daqp", "osqp"):
        qp = DcmStepQP(params(solver=solver, osqp_eps=1e-10))
        out = qp.update_and_solve(q)
        assert out.status == SOLVED
        check_constraints(qp, out, tol=1e-6)
        solutions[solver] = (out, qp)
    a, b = solutions["daqp"][0], solutions["osqp"][0]
    np.testing.assert_allclose(a.x, b.x, atol=1e-5)  # optimality: an independent solver finds the same point
    out = a
    assert p["t_min"] - 1e-9 <= out.duration <= p["t_max"] + 1e-9
    moved = out.footholds[0] - feet[0]
    # the foothold moves with the DCM error and/or the step is shortened to catch it sooner
    assert moved @ jump > 0 or out.duration < p["t_nom"] - 1e-3
    if direction[0] == 1:
        assert moved[0] > 0.01 and out.duration < p["t_nom"]  # forward push: longer and quicker step


def test_qp_objective_is_minimal_among_feasible_perturbations():
    """A KKT-free optimality check: no feasible direction lowers the cost."""
    p = params()
    qp = DcmStepQP(p)
    q, _, _ = nominal_state(p, (0.1, 0.05, 0.3))
    q.xi = q.xi + np.array([0.03, -0.02])
    out = qp.update_and_solve(q)
    x0 = np.asarray(out.x)
    c0 = qp.cost(x0)
    eq = qp.lo == qp.hi
    a_eq = qp.A[eq]
    _, _, vt = np.linalg.svd(a_eq)
    null = vt[a_eq.shape[0]:].T  # directions that keep (5b, 5c)
    rng = np.random.default_rng(0)
    feasible = 0
    for _ in range(200):
        x = x0 + null @ rng.normal(0, 1e-3, null.shape[1])
        ax = qp.A @ x
        if np.all(ax[~eq] >= qp.lo[~eq]) and np.all(ax[~eq] <= qp.hi[~eq]):
            feasible += 1
            assert qp.cost(x) >= c0 - 1e-9
    assert feasible >= 100, feasible  # the check really ran (an active bound would make most samples infeasible)


def test_reachability_box_keeps_the_legs_from_crossing():
    p = params()
    qp = DcmStepQP(p)
    q, _, _ = nominal_state(p, (0.0, 0.0, 0.0), stance=RIGHT, heading=0.0, p0=(0.0, -0.07))
    q.xi = q.xi + np.array([0.0, -0.5])  # a huge push to the right while standing on the right foot
    out = qp.update_and_solve(q)
    l1 = out.footholds[0] - q.p0
    assert l1[1] >= p["step_width_min"] - 1e-6  # the left foot still lands left of the right one
    check_constraints(qp, out, tol=1e-6)


def test_lipm_study_lateral_com_swing_grows_with_step_duration():
    """The paper's Fig. 3: 0.3 m CoM height, 0.1 m/s, step width 0.1 m."""
    swings = []
    for t_nom in (0.18, 0.22, 0.30, 0.40):
        p = params(t_nom=t_nom, t_min=0.8 * t_nom, t_max=1.4 * t_nom, step_width=0.1)
        walker = LipmWalker(p, 0.30)
        walker.start_on_nominal((0.1, 0.0, 0.0))
        ys, xs = [], []
        while walker.t < 4.0:
            walker.step()
            ys.append(walker.c[1])
            xs.append(walker.c[0])
        half = len(ys) // 2
        swings.append(max(ys[half:]) - min(ys[half:]))
        assert (xs[-1] - xs[half]) / (walker.t / 2) == pytest.approx(0.1, abs=0.01)  # it walks at the command
    assert all(a < b for a, b in zip(swings, swings[1:])), swings


def test_command_filter_clamps_rejects_decays_and_rate_limits():
    p = params()
    f = CommandFilter(p)
    assert not f.set([math.nan, 0, 0], 0.0) and f.rejected == 1
    assert f.set([5.0, -5.0, 9.0], 0.0) and f.clamped == 1
    np.testing.assert_allclose(f.target, [p["max_vx"], -p["max_vy"], p["max_wz"]])
    f.set([0.2, 0.0, 0.0], 0.0)
    for i in range(3):
        f.on_step(0.1 * i)
    assert f.active[0] == pytest.approx(min(0.2, 3 * p["cmd_step_delta_vx"]))
    later = p["cmd_timeout_s"] + 1.0
    assert f.stale(later)
    for i in range(20):
        f.on_step(later + i)
    np.testing.assert_allclose(f.active, 0.0)  # a stale command decays to zero


def test_gait_phase_switches_on_touchdown_and_faults_on_a_missing_one():
    p = params()
    planner = FootstepPlanner(p)
    feet = {LEFT: np.array([0.0, 0.07, 0.0]), RIGHT: np.array([0.0, -0.07, 0.0])}
    planner.start(0.0, RIGHT, feet[RIGHT], OMEGA, 0.0)
    q, _, _ = nominal_state(p, (0.0, 0.0, 0.0), stance=RIGHT, heading=0.0, p0=(0.0, -0.07), t0=0.0)
    xi = q.xi
    plan = planner.tick(0.05, xi, OMEGA, 0.0, feet, swing_contact=True)  # too early: ignored
    assert plan.stance == RIGHT and not plan.touchdown
    plan = planner.tick(p["t_nom"], xi, OMEGA, 0.0, feet, swing_contact=True)
    assert plan.touchdown and plan.stance == LEFT and plan.step_count == 1
    np.testing.assert_allclose(plan.stance_foot, feet[LEFT])
    t_end = p["t_nom"] + plan.duration + p["max_overrun"] + 0.01
    plan = planner.tick(t_end, xi, OMEGA, 0.0, feet, swing_contact=False)
    assert "no touchdown" in plan.reason


def test_no_replanning_in_the_last_50_ms_of_a_step():
    p = params()
    planner = FootstepPlanner(p)
    feet = {LEFT: np.array([0.0, 0.07, 0.0]), RIGHT: np.array([0.0, -0.07, 0.0])}
    planner.start(0.0, RIGHT, feet[RIGHT], OMEGA, 0.0)
    q, _, _ = nominal_state(p, (0.0, 0.0, 0.0), stance=RIGHT, heading=0.0, p0=(0.0, -0.07), t0=0.0)
    before = planner.tick(0.01, q.xi, OMEGA, 0.0, feet, False)
    frozen = before.footholds.copy()
    late = planner.duration - 0.5 * p["adapt_cutoff"]
    after = planner.tick(late, q.xi + np.array([0.05, 0.05]), OMEGA, 0.0, feet, False)
    np.testing.assert_array_equal(after.footholds, frozen)


def test_solver_failure_keeps_the_previous_plan_and_is_counted(monkeypatch):
    p = params()
    planner = FootstepPlanner(p)
    feet = {LEFT: np.array([0.0, 0.07, 0.0]), RIGHT: np.array([0.0, -0.07, 0.0])}
    planner.start(0.0, RIGHT, feet[RIGHT], OMEGA, 0.0)
    q, _, _ = nominal_state(p, (0.0, 0.0, 0.0), stance=RIGHT, heading=0.0, p0=(0.0, -0.07), t0=0.0)
    good = planner.tick(0.01, q.xi, OMEGA, 0.0, feet, False)
    kept = good.footholds.copy()
    from bruce_common.qp import QPResult

    monkeypatch.setattr(planner.qp.backend, "solve",
                        lambda *a, **kw: QPResult(np.full(planner.qp.n, np.nan), -2, 1.0))
    bad = planner.tick(0.02, q.xi, OMEGA, 0.0, feet, False)
    assert planner.qp_failures == 1
    np.testing.assert_array_equal(bad.footholds, kept)
    assert np.all(np.isfinite(bad.footholds)) and math.isfinite(bad.duration)


@pytest.mark.parametrize("cmd", COMMANDS)
@pytest.mark.parametrize("stance", [LEFT, RIGHT])
def test_fast_flat_index_writes_equal_the_qp_built_block_by_block(cmd, stance):
    """update_and_solve writes eq. (5) through precomputed flat indices; build_dense writes it block by block
    from the equations. They must agree for any state (here: random DCMs, stances, headings, phases)."""
    qp = DcmStepQP(params())
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = StepQPInput(rng.normal(0.0, 0.1, 2), rng.normal(0.0, 0.3, 2), float(rng.uniform(0.0, 0.15)),
                        OMEGA * float(rng.uniform(0.9, 1.1)), stance, float(rng.uniform(-3.0, 3.0)), np.array(cmd))
        qp.update_and_solve(q)
        qp.internal_checks(q)  # raises, naming the block and the column, if one number differs


def test_internal_checks_name_the_block_of_a_wrong_entry_and_debug_mode_runs_them():
    qp = DcmStepQP(params())
    q, _feet, _offsets = nominal_state(qp.p, (0.3, 0.0, 0.0))
    qp.update_and_solve(q)
    qp.A[2 * qp.N + 2, qp.ip(2)] += 0.5  # (5d), step 2, the x row, column p2x
    with pytest.raises(AssertionError, match=r"A\[5d reach k=2 row 0, p2x\]"):
        qp.internal_checks(q)
    debug = DcmStepQP(params(debug_checks=True))
    calls = []
    debug.internal_checks = lambda q_: calls.append(q_)
    debug.update_and_solve(q)
    assert calls == [q]


def test_annotated_constraint_matrix_reads_as_eq_5():
    """The printed layout of A: (5b) couples p_1, b_1 and eta; (5c) p_k + b_k - p_(k-1) - E b_(k-1); (5d) R^T blocks;
    (5e) eta alone. Heading 0, so R = I and the reachability rows are plain differences."""
    qp = DcmStepQP(params())
    q, _feet, _offsets = nominal_state(qp.p, (0.3, 0.0, 0.0), heading=0.0)
    qp.update_and_solve(q)
    text = qp.annotated()
    cols = qp.column_names()
    assert cols[:4] == ["p1x", "p1y", "b1x", "b1y"] and cols[-1] == "eta" and len(cols) == qp.n
    rows = {line[:22].strip(): line[22:].split() for line in text.splitlines()[1:]}
    e = math.exp(OMEGA * qp.p["t_nom"])

    def entries(label):
        return {c: float(v) for c, v in zip(cols, rows[label]) if v != "."}

    assert set(entries("5b dynamics k=1 x")) == {"p1x", "b1x", "eta"}
    assert entries("5c dynamics k=2 y") == pytest.approx({"p2y": 1.0, "b2y": 1.0, "p1y": -1.0, "b1y": -e}, rel=1e-2)
    assert entries("5d reach k=1 x") == {"p1x": 1.0}
    assert entries("5d reach k=3 y") == {"p3y": 1.0, "p2y": -1.0}
    assert entries("5e timing") == {"eta": 1.0}
    assert len(rows) == qp.m


@pytest.mark.parametrize("push_duration", [0.0, 0.1])
def test_a_push_moves_the_lipm_walkers_dcm_by_the_closed_form(push_duration):
    """The LIPM reference of the push bench gets the robot's push: J over D as a constant force. Within one stance
    (the foot fixed) the DCM then moves by J (e^(omega D) - 1) / (m omega^2 D) at the push's end, an impulse at its
    start by J e^(omega D) / (m omega): the same impulse spread over 0.1 s moves the DCM 22 % less."""
    from bruce_planner.lipm import max_recoverable_impulse

    p, z, mass, j, t0, d = params(), 0.36, 4.45, 1.5, 0.02, 0.1
    walkers = [LipmWalker(p, z, mass), LipmWalker(p, z, mass)]
    for w in walkers:
        w.start_on_nominal((0.3, 0.0, 0.0))
    while walkers[0].t < t0 - 1e-9:
        for w in walkers:
            w.step()
    walkers[1].push((j, 0.0), push_duration)
    while walkers[0].t < t0 + d - 1e-9:
        for w in walkers:
            w.step()
    om = walkers[0].omega
    expected = (j * (math.exp(om * d) - 1) / (mass * om * om * d) if push_duration
                else j * math.exp(om * d) / (mass * om))
    moved = walkers[1].dcm - walkers[0].dcm
    assert walkers[1].stance == walkers[0].stance  # still the same step
    assert moved[0] == pytest.approx(expected, rel=0.03) and abs(moved[1]) < 1e-9
    if push_duration:  # run_push pushes the same way: spread over 0.1 s, early in a step, the same impulse is easier
        bound = [max_recoverable_impulse(p, z, (1.0, 0.0), t_push=t0, duration=3.0, cmd=(0.3, 0.0, 0.0),
                                         push_duration=dur) for dur in (0.0, d)]
        assert bound[1] > 1.1 * bound[0], bound


def test_the_push_benchs_lipm_bound_is_that_of_the_robots_pushed_stance():
    """A world direction pushes towards the stance foot in one stance and away from it in the other, so the robot's
    push cell is compared with the LIPM walker pushed in the same stance. The walker is mirror-symmetric: its
    left-stance bound of a direction is its right-stance bound of the mirrored direction (computed here, not
    assumed), and late in a step the stance changes a sideways bound by far more than the bisection's resolution."""
    from bruce_experiments import bench_robustness as br

    z, tol = 0.36, br.LIPM_TOL
    left = br.lipm_bound(90.0, 0.8, z, tol, stance="left")
    assert left == pytest.approx(br.lipm_bound(270.0, 0.8, z, tol, stance="right"), abs=tol)
    assert left > br.lipm_bound(90.0, 0.8, z, tol, stance="right") + 4 * tol  # left towards the swing side: easier
    with pytest.raises(ValueError, match="stance"):
        br.lipm_bound(90.0, 0.8, z, tol, stance="both")
