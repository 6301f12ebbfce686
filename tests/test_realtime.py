"""The graph in real time (issue 14): `bruce launch sim` with the sim paced to the wall clock, a scripted user
requests STANDING, holds 10 s, requests WALKING and drives /cmd_vel at 0.2 m/s for 20 s: no fall, no fault,
the robot moved forward. The figures of this run (latency, late commands, CPU) are `bruce bench perf`'s."""

import pytest

from bruce_bringup.graph import GraphOptions, graph_specs
from bruce_experiments.drive import drive

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]


# Real time on 2 cores: a machine busy with something else beside the suite can make it miss (a stale state), so one
# rerun; it passed in every full fresh-clone suite run of session 6 here (see docs/testing.md).
@pytest.mark.flaky(reruns=1)
def test_the_real_time_graph_stands_and_walks_on_cmd_vel(ros_domain, tmp_path):
    r = drive(graph_specs(GraphOptions(profile="sim", lockstep=False)), stand_s=10.0, walk_s=20.0,
              cmd=(0.2, 0.0, 0.0), log_dir=tmp_path / "logs")
    assert r.reached_standing, r
    assert not r.failed, (r.modes, r.reasons, r.dead_nodes)
    assert r.walked_s >= 20.0 - 0.05, r
    assert r.distance_m > 0.5 * 0.2 * 20.0, r  # walked forward (the estimate's odometry)
    assert r.mode_at_end == 2, r
