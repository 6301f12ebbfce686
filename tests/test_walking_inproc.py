"""Closed-loop walking in-process (sim + estimator + planner + WBC with swing IK), no DDS."""

import numpy as np
import pytest

from bruce_experiments.inproc import InprocRunner


@pytest.fixture(scope="module")
def forward_walk():
    runner = InprocRunner()
    runner.run_until(1.0)  # stand
    runner.set_command(0.2, 0.0, 0.0)
    runner.start_walking()
    runner.bias_samples_at_walk = runner.est.bias_learning_samples
    return runner, runner.run_until(7.0)


def test_walks_forward_for_6_s_without_falling(forward_walk):
    runner, log = forward_walk
    assert not log.fell
    assert max(log.tilt) < 20.0
    assert runner.planner.step_count >= 20
    assert all(s == 1 for s in log.qp_status)


def test_moves_forward_and_adapts_step_timing_within_bounds(forward_walk):
    runner, log = forward_walk
    t, com = np.array(log.t), np.array(log.com)
    i0 = np.searchsorted(t, 4.0)
    v = (com[-1, :2] - com[i0, :2]) / (t[-1] - t[i0])
    assert abs(v[0] - 0.2) < 0.05  # commanded 0.2 m/s (with the planner's velocity calibration); measured 0.235
    assert abs(v[1]) < 0.1
    p = runner.planner.p
    durations = np.array([d for d in log.step_duration if np.isfinite(d)])
    assert durations.min() >= p["t_min"] - 1e-9 and durations.max() <= p["t_max"] + 1e-9
    assert durations.std() > 1e-3  # the timing is adapted, not fixed


def test_swing_ankle_follows_its_trajectory(forward_walk):
    """Issue 6: the swing ankle tracks its regenerated quintic (stance foot fixed in contact)
    within 1 cm; measured here p50 3 mm, p99 10 mm."""
    _runner, log = forward_walk
    err = np.asarray(log.swing_err)
    assert len(err) > 1000
    assert np.percentile(err, 90) < 0.01
    assert err.max() < 0.02


def test_no_gyro_bias_is_learnt_while_walking(forward_walk):
    """The gait's accelerations are no gravity reference: the bias integral stays frozen while walking (it was
    learning a false pitch-rate bias that put the pitch estimate 1.9 deg off after 30 s at 0.3 m/s), and the
    attitude estimate stays within 0.8 deg of the truth on average over the last 2 s (measured 0.51 deg, the
    same as with no bias integral at all)."""
    runner, log = forward_walk
    assert runner.bias_samples_at_walk > 100  # learnt while standing
    walking_ticks = len(log.t) - 500  # 6 s of walking at 500 Hz
    # only the ticks before the first lift-off, both feet down and still (measured: 4)
    assert runner.est.bias_learning_samples - runner.bias_samples_at_walk < 0.01 * walking_ticks
    assert np.mean(log.est_ori_err_deg[-1000:]) < 0.8


def test_the_bench_push_walk_reports_the_stance_side_its_seed_gives():
    """`bruce bench robustness` pushes in world directions; the stance foot of the pushed step is the noise seed's
    doing (the first swing foot is the one the DCM is farther from): seed 0, the bench's, pushes in left stance,
    seed 1 in right stance (scripts/push_seeds.py splits its counts by it). A moderate forward push is survived."""
    from bruce_experiments import bench_robustness as br

    sides = {}
    for seed in (0, 1):
        info = {}
        assert br.push_survived(0.0, 0.4, 1.0, seed=seed, recover_s=1.5, info=info)
        sides[seed] = info["stance"]
    assert sides == {0: "left", 1: "right"}
