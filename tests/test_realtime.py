"""The graph in real time (issue 14): `bruce launch sim` with the sim paced to the wall clock, a scripted user
requests STANDING, holds 10 s, requests WALKING and drives /cmd_vel at 0.2 m/s for 20 s: no fall, no fault,
the robot moved forward. The figures of this run (latency, late commands, CPU) are `bruce bench perf`'s."""

import warnings

import pytest

from bruce_bringup.graph import GraphOptions, graph_specs
from bruce_experiments.drive import drive

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]


# Real time on 2 cores: a machine busy with something else beside the suite can make it miss (a stale state), so one
# rerun; it passed in every full fresh-clone suite run of session 6 here (see docs/testing.md).
# The real-time budget is for a machine of the robot computer's speed. This VM runs up to twice as slow from one
# run to the next (bruce_experiments.machine), which the graph has the slack for; in session 15 it ran about 3x slower
# for hours, and the graph fell in 2 of 3 fresh-clone runs' first tries (once while standing). Slower than
# MAX_SLOWDOWN the test is skipped, with the measured speed in the reason: a real-time result says nothing there.
MAX_SLOWDOWN = 2.5


@pytest.mark.flaky(reruns=1)
def test_the_real_time_graph_stands_and_walks_on_cmd_vel(ros_domain, tmp_path):
    from bruce_experiments import machine

    ref = machine.alone()
    if ref["slowdown"] > MAX_SLOWDOWN:
        pytest.skip(f"this machine runs {ref['slowdown']:.1f}x slower than the speed the real-time budget is for "
                    f"(reference workload p50 {ref['p50']:.0f} us against {machine.FAST_P50_US:.0f}; limit "
                    f"{MAX_SLOWDOWN}x)")
    logs = tmp_path / "logs"
    r = drive(graph_specs(GraphOptions(profile="sim", lockstep=False)), stand_s=10.0, walk_s=20.0,
              cmd=(0.2, 0.0, 0.0), log_dir=logs)
    failed = [name for name, ok in (("reached STANDING", r.reached_standing), ("no fall or fault", not r.failed),
                                    ("walked 20 s", r.walked_s >= 20.0 - 0.05),
                                    ("moved forward", r.distance_m > 0.5 * 0.2 * 20.0),  # the estimate's odometry
                                    ("WALKING at the end", r.mode_at_end == 2)) if not ok]
    why = f"{failed}: {r}\n{_tails(logs)}"  # a failure on a CI machine says what the nodes logged
    if failed:  # also in the warnings summary: a failure that its rerun passes is otherwise not shown anywhere
        warnings.warn(f"real-time graph run failed: {why}", stacklevel=1)
    assert not failed, why


def _tails(logs, lines: int = 12) -> str:
    return "\n".join(f"--- {f.name}\n" + "\n".join(f.read_text(errors="replace").splitlines()[-lines:])
                     for f in sorted(logs.glob("*.log")))
