"""Faults and bad input injected into the running graph (issue 15): the robot stays safe, nothing is hidden.
The same injections as `bruce chaos` (bruce_experiments.chaos), with their pass criteria."""

import pytest

from bruce_experiments import chaos

from .conftest import PARAMS

pytestmark = [pytest.mark.ros, pytest.mark.timeout(300)]


def _ok(out):
    assert out.ok, (out.observed, out.details)
    return out


def test_a_paused_controller_in_lockstep_is_not_a_fault(ros_domain, tmp_path):
    """15.2: SIGSTOP of the control process for 1 s used to trip the 0.5 s wall-clock watchdog (FAULT, the robot
    collapsed, re-arming refused); in lockstep the robot's time now waits for it."""
    out = _ok(chaos.paused_controller(1.0, log_dir=tmp_path))
    assert out.details["watchdog_trips"] == 0 and out.details["mode_after"] == 1


def test_a_flood_of_invalid_commands_is_counted_and_does_not_starve_the_valid_ones(ros_domain, tmp_path):
    """15.3: a Python publisher's flood of NaN commands (~10-20 kHz here) used to make the sim time out and damp;
    the rejected ones the node sees are counted and the controller's commands still get through."""
    out = _ok(chaos.invalid_command_flood(3.0, log_dir=tmp_path))
    d = out.details
    assert d["rejected_counted"] > 0 and d["watchdog_trips"] == 0
    assert d["valid_accepted"] > 0.8 * 500 * 3.0 * 0.5  # the controller kept commanding (lockstep: >= 0.5x here)


def test_an_extreme_cmd_vel_is_clamped_reported_and_walked(ros_domain, tmp_path):
    """15.8: a 100 m/s /cmd_vel was clamped silently; now /diagnostics counts it and the target shows the limit."""
    out = _ok(chaos.extreme_cmd_vel(log_dir=tmp_path))
    assert out.details["cmd_vel_clamped"] > 0 and out.details["cmd_target"].startswith("0.500")


def test_a_dead_planner_while_walking_ends_in_standing(ros_domain, tmp_path):
    """15.10: the planner killed while walking used to mean FAULT, damping and a fall 0.58 s later. The planner runs
    beside the lockstep here, so the kill lands at a different phase of the step in every run: this used to stand in
    5 of 10 runs (3 fell after standing up with the DCM at the edge of the feet; in 2 the first plan of the walk came
    later than plan_timeout_s). With capture steps until the DCM is inside the feet and the first plan's own
    timeout: 8 of 8 here. tests/test_controller.py has the phases that failed, in-process."""
    from bruce_common.params import load_node_params
    from bruce_planner.config import NODE_NAME as PLANNER
    from bruce_planner.config import PLANNER_PARAMS
    from bruce_wbc.config import NODE_NAME, WBC_PARAMS

    out = _ok(chaos.planner_dies(log_dir=tmp_path))
    p = load_node_params(NODE_NAME, WBC_PARAMS, PARAMS / "wbc.yaml")
    t_max = load_node_params(PLANNER, PLANNER_PARAMS, PARAMS / "planner.yaml")["t_max"]
    # standing within the current step and the capture steps the controller may add
    bound = p["plan_timeout_s"] + t_max + p["stop_timeout_s"] + p["stop_max_steps"] * p["stop_step_duration_s"]
    assert out.time_to_safe_s is not None and out.time_to_safe_s < bound, out.details


@pytest.mark.flaky(reruns=1)  # a stall of bruce-control longer than lockstep_timeout_s would release one tick
def test_a_lockstep_result_does_not_depend_on_the_machines_load(ros_domain, tmp_path):
    """Issue 22 (time): the lockstep graph standing and pushed, once alone and once beside a CPU hog: the same
    robot, to the last bit, at every sample, and the probe lost none (it is part of the lockstep: the sim runs at
    most a window ahead of it, and the push is sent to the sim paused at its tick). Before, the probe fell behind
    beside the hog and the publishers' keep-last histories overwrote what it had not read (CI: 83 of 200 samples
    kept, 3 tries failed), and a push landed at whichever tick its request met."""
    import subprocess
    import sys

    import numpy as np

    from bruce_experiments.scenario import Push, Scenario, run_graph

    sc = Scenario(duration=2.0, walk_at=None, pushes=[Push(6.0, 3.0, 1.0, 0.1)])
    runs = []
    for hog in (False, True):
        proc = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if hog else None
        try:
            runs.append(run_graph(sc, log_dir=tmp_path / f"hog{int(hog)}"))
        finally:
            if proc is not None:
                proc.kill()
    a, b = runs
    # every 100 Hz sample from the first valid estimate (0.1 s) to the end, in both runs
    expected = [round(0.01 * k, 6) for k in range(10, 201)]
    assert [round(t, 6) for t in a.t] == expected, a.streams
    assert [round(t, 6) for t in b.t] == expected, b.streams
    moved = max(abs(p[0] - a.base[0][0]) for p in a.base)
    assert moved > 1e-3, moved  # the push did move the robot
    for i in range(len(expected)):
        assert np.array_equal(a.base[i], b.base[i]) and np.array_equal(a.dcm[i], b.dcm[i]), a.t[i]
