"""The paper's experiments as scenarios (in-process lockstep: the same cores as the nodes),
plus the mode changes on the full graph. Pass criteria: no fall, command tracked, plan adapted."""

import math

import numpy as np
import pytest

from bruce_experiments.scenario import Push, Scenario, metrics, plot_fig4, run_graph, run_inproc

VEL_TOL = 0.05  # [m/s] after calibration (issue 7)
YAW_TOL = 0.05  # [rad/s] (measured mean over the seeds <= 0.018, one run <= 0.04)
# turning in place: the sideways drift, mean over the seeds (session 14: 0.015 m/s at 0.5 rad/s; 0.039 before the
# swing foot's yaw had its own trajectory, with its rate, for the QP and the leg IK)
TURN_VEL_TOL = 0.03  # [m/s]
SEEDS = (0, 1, 2)  # sensor-noise seeds a chaotic closed-loop run is decided over


@pytest.mark.parametrize("cmd", [(0.3, 0.0, 0.0), (-0.2, 0.0, 0.0), (0.0, 0.1, 0.0), (0.0, -0.1, 0.0),
                                 (0.0, 0.0, 0.5), (0.2, 0.05, 0.3)],
                         ids=["forward", "backward", "left", "right", "turn", "combined"])
def test_omnidirectional_walking_tracks_the_command(cmd):
    """Decided over three seeds with sensor noise on (one run's velocity error is chaotic: it moves with the seed
    and the BLAS kernel's rounding): none falls, and the mean tracking error over the seeds is within VEL_TOL /
    YAW_TOL. Measured over seeds 0-4 (in-process, 500 Hz): no fall in 30 runs; per-run velocity error 0.003-0.047
    m/s (the largest backward), yaw-rate error <= 0.04 rad/s; mean over seeds 0-2 at most 0.039 m/s (backward)."""
    errs = []
    for seed in SEEDS:
        sc = Scenario(duration=5.0, commands=[(0.0, *cmd)], sensor_noise=True, seed=seed)
        m = metrics(sc, run_inproc(sc))
        assert not m["fell"], seed
        v = m["mean_velocity"]
        errs.append((math.hypot(v[0] - cmd[0], v[1] - cmd[1]), abs(v[2] - cmd[2])))
    vel, yaw = (sum(e[k] for e in errs) / len(errs) for k in (0, 1))
    assert vel < (TURN_VEL_TOL if cmd[:2] == (0.0, 0.0) else VEL_TOL) and yaw < YAW_TOL, errs


def test_the_measured_velocity_of_a_walk_on_an_arc_is_its_body_frame_velocity():
    """velocity_segments on an analytic walk: 0.3 m/s forward at 0.5 rad/s (a circle of 0.6 m radius) with a
    step's lateral sway. The chord between the segment's ends, in the mean heading's frame, measured 0.20 m/s
    here; the CoM's increments in the body frame of their own instant give the command back."""
    from bruce_experiments.scenario import Series, velocity_segments

    v, w, sway, f_step = 0.3, 0.5, 0.02, 1.0 / (2 * 0.22)
    t = np.arange(0.0, 8.0 + 1e-9, 0.01)
    psi = w * t
    lat = sway * np.sin(2 * np.pi * f_step * t)
    com = np.stack([v / w * np.sin(psi) - lat * np.sin(psi), v / w * (1 - np.cos(psi)) + lat * np.cos(psi),
                    np.full_like(t, 0.3)], 1)
    s = Series(t=list(t), com=list(com), yaw=list(np.arctan2(np.sin(psi), np.cos(psi))))
    sc = Scenario(duration=8.0, commands=[(0.0, v, 0.0, w)], walk_at=1.0)
    (seg,) = velocity_segments(sc, s)
    vx, vy, wz = seg["measured"]
    assert abs(vx - v) < 0.005 and abs(vy) < 0.01 and abs(wz - w) < 1e-3, seg["measured"]


@pytest.fixture(scope="module", params=SEEDS)
def push_run(request):
    """The paper's four pushes while walking, sensor noise on, once per seed: each test below holds for every
    seed (a push run is chaotic; one seed would decide on one trajectory)."""
    pushes = [Push(0.0, 12.0, 2.0, 0.1), Push(0.0, -12.0, 4.0, 0.1), Push(12.0, 0.0, 6.0, 0.1),
              Push(-12.0, 0.0, 8.0, 0.1)]
    sc = Scenario(duration=10.0, commands=[(0.0, 0.3, 0.0, 0.0)], pushes=pushes, sensor_noise=True, seed=request.param)
    s = run_inproc(sc)
    return sc, s, metrics(sc, s)


def test_push_recovery_as_in_the_paper(push_run):
    _sc, _s, m = push_run
    assert not m["fell"]
    assert m["duration_s"] >= 9.99
    assert m["max_tilt_deg"] < 15.0  # measured 3.0-3.1 deg over seeds 0-2 (500 Hz, noise on; 8.2-8.8 before session 9)


def test_pushes_adapt_step_location_and_duration(push_run, tmp_path):
    sc, s, m = push_run
    t = np.asarray(s.t)
    T = np.asarray(s.step_duration)
    steady = np.nanmedian(T[(t > 1.5) & (t < 1.95)])
    # The planner moves the steps and their timing as its LIPM says. With Table I's weights that model answers a
    # sagittal 1.2 N s push with the step location (the ideal LIPM walker under the same planner: T* within 3 ms)
    # and a lateral one with the timing as well. Measured over seeds 0-2 (in-process, noise on): after the sagittal
    # pushes a step 3.5-17 cm longer or shorter in the push's direction, T* within 9 ms; after the lateral ones T*
    # 7.5-40 ms shorter.
    stance, feet = np.asarray(s.stance), np.asarray(s.feet)
    first = np.where(np.diff(stance) != 0)[0] + 1
    first = first[stance[first] >= 0]  # the first tick of each stance
    foot = np.array([feet[i, 0:2] if stance[i] == 0 else feet[i, 2:4] for i in first])
    step_x, t_step = np.diff(foot[:, 0]), t[first[1:]]
    t_dev = []
    for p in sc.pushes:
        t_dev.append(np.nanmax(np.abs(T[(t >= p.t0) & (t < p.t0 + 0.4)] - steady)))
        if p.fx != 0.0:  # a sagittal push: one of the next two steps lengthens (forward) or shortens (backward)
            before = np.median(step_x[(t_step > p.t0 - 0.8) & (t_step < p.t0)])
            after = step_x[(t_step >= p.t0) & (t_step < p.t0 + 0.5)][:2]
            assert np.max(np.sign(p.fx) * (after - before)) > 0.03, (p, before, after)
    assert max(t_dev) > 0.015, t_dev  # and the timing adapts: towards t_min after the lateral pushes
    assert m["min_step_duration_s"] >= 0.18 - 1e-9 and m["max_step_duration_s"] <= 0.30 + 1e-9
    # the lateral pushes move the feet sideways: the y footprint shifts with the push direction
    feet_y = np.asarray(s.feet)[:, [1, 3]].mean(axis=1)
    y_before, y_after = feet_y[np.searchsorted(t, 1.9)], feet_y[np.searchsorted(t, 2.6)]
    assert y_after - y_before > 0.02  # pushed to +y (left) at 2 s
    plot_fig4(sc, s, tmp_path / "fig4.png")
    assert (tmp_path / "fig4.png").stat().st_size > 10_000




def test_walks_on_random_1_cm_slats_for_most_seeds():
    """The paper's slats: random 1 cm boards at 0.3 m/s for 10 s. Measured at 500 Hz (in-process): seeds 2, 3, 4
    and 5 walk (2.7-2.9 m); seed 1 falls at 1.7 m (its feet straddle slat edges). What holds, and what this
    asserts: at least two of seeds 1-3 walk. (At 1 kHz all three walked.)"""
    walked = []
    for seed in (1, 2, 3):
        sc = Scenario(duration=10.0, commands=[(0.0, 0.3, 0.0, 0.0)], terrain="slats", terrain_height=0.01,
                      seed=seed)
        m = metrics(sc, run_inproc(sc))
        walked.append(not m["fell"] and m["distance_m"][0] > 2.0)
    assert sum(walked) >= 2, walked


def test_walks_on_soft_ground():
    sc = Scenario(duration=6.0, commands=[(0.0, 0.3, 0.0, 0.0)], terrain="soft", seed=1)
    m = metrics(sc, run_inproc(sc))
    assert not m["fell"], m["max_tilt_deg"]
    assert m["distance_m"][0] > 0.5


@pytest.mark.parametrize("seed", [1, 2])
def test_walks_on_sliding_boards_that_do_slide(seed):
    """Loose 0.3 kg boards whose floor friction (0.4) is below the gait's peak friction demand (flat
    ground at 0.3 m/s: p50 0.30, p99 0.57 of |F_xy| / F_z): they slide under the feet, the stance-leg
    kinematics lie about the base velocity, and the estimator's slip gate has to catch it. Measured:
    without the gate (velocity_gain 50) 5 of 9 noisy runs fell; with it 9 of 9 walked."""
    sc = Scenario(duration=6.0, commands=[(0.0, 0.3, 0.0, 0.0)], terrain="sliding", seed=seed, sensor_noise=True)
    m = metrics(sc, run_inproc(sc))
    assert m["terrain_moved_m"] > 0.05  # the boards really slid (summed over the boards)
    assert not m["fell"], m["max_tilt_deg"]
    assert m["distance_m"][0] > 1.0


@pytest.mark.ros
@pytest.mark.timeout(600)
def test_graph_stand_walk_stand_damp_on_command(ros_domain, tmp_path):
    sc = Scenario(duration=5.5, commands=[(0.0, 0.2, 0.0, 0.0), (3.0, 0.0, 0.0, 0.0)], walk_at=1.0, stand_at=3.5,
                  damp_at=5.0)
    s = run_graph(sc, log_dir=tmp_path / "logs", wall_timeout=400.0)
    m = metrics(sc, s)
    assert not m["fell"]
    modes = [mode for _t, mode in m["modes"]]
    # STANDING -> WALKING -> STANDING -> DAMPING, in this order
    order = [1, 2, 1, 3]
    it = iter(modes)
    assert all(any(x == want for x in it) for want in order), m["modes"]
    assert m["steps"] >= 5
    assert m["distance_m"][0] > 0.1


@pytest.mark.slow
def test_velocity_calibration_in_the_params_is_current():
    """`bruce calibrate` re-measured: the calibration in params/planner.yaml is within 15 %."""
    from bruce_common.params import load_node_params
    from bruce_experiments.calibrate import measure
    from bruce_planner.config import NODE_NAME, PLANNER_PARAMS

    p = load_node_params(NODE_NAME, PLANNER_PARAMS)
    res = measure(progress=lambda *_: None)
    assert np.allclose(res["vel_scale"], p["vel_scale"], rtol=0.15), res
    assert np.allclose(res["vel_offset"], p["vel_offset"], atol=0.05), res
