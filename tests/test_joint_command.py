"""The joint-command contract shared by the sim and the BEAR driver."""

import math

import numpy as np
import pytest

from bruce_description.joint_command import (
    MODE_DAMPING,
    MODE_DIRECT_FORCE,
    MODE_POSITION,
    CommandRejected,
    CommandWatchdog,
    parse_command,
)
from bruce_description.model import JOINT_NAMES

N = len(JOINT_NAMES)


def fields(**over):
    f = dict(mode=MODE_DIRECT_FORCE, names=list(JOINT_NAMES), position=np.arange(N) * 0.1,
             velocity=np.zeros(N), effort=np.ones(N), kp=np.full(N, 10.0), kd=np.full(N, 1.0), stamp=1.0,
             kp_max=500.0, kd_max=20.0)
    f.update(over)
    return f


def test_valid_command_is_accepted_in_model_order():
    cmd = parse_command(**fields())
    np.testing.assert_allclose(cmd.q_ref, np.arange(N) * 0.1)
    assert cmd.mode == MODE_DIRECT_FORCE and cmd.stamp == 1.0


def test_names_in_another_order_are_reordered():
    names = list(reversed(JOINT_NAMES))
    cmd = parse_command(**fields(names=names, position=np.arange(N)[::-1] * 0.1))
    np.testing.assert_allclose(cmd.q_ref, np.arange(N) * 0.1)


@pytest.mark.parametrize("over,match", [
    (dict(names=list(JOINT_NAMES[:-1]) + ["elbow"]), "joint names"),
    (dict(names=list(JOINT_NAMES[:-1])), "joint names"),
    (dict(position=np.zeros(N - 1)), "position has 9 values"),
    (dict(kd=[]), "kd has 0 values"),
    (dict(effort=np.r_[np.zeros(N - 1), math.nan]), "effort contains NaN"),
    (dict(velocity=np.r_[math.inf, np.zeros(N - 1)]), "velocity contains NaN or inf"),
    (dict(kp=np.full(N, -1.0)), "kp outside"),
    (dict(kd=np.full(N, 100.0)), "kd outside"),
    (dict(mode=7), "unknown mode"),
])
def test_bad_commands_are_rejected_with_a_reason(over, match):
    with pytest.raises(CommandRejected, match=match):
        parse_command(**fields(**over))


def test_empty_damping_command_is_valid_and_position_mode_drops_feedforward():
    assert parse_command(**fields(mode=MODE_DAMPING, names=[], position=[], velocity=[], effort=[],
                                  kp=[], kd=[])).mode == MODE_DAMPING
    assert np.all(parse_command(**fields(mode=MODE_POSITION)).tau_ff == 0)


def test_watchdog_trips_after_timeout_and_recovers():
    wd = CommandWatchdog(0.02)
    assert wd.stale(0.0)  # never fed
    wd.feed(1.0)
    assert not wd.stale(1.019)
    assert wd.stale(1.0201)
    assert wd.trips == 1
    assert wd.stale(1.05) and wd.trips == 1  # one trip per outage
    wd.feed(1.06)
    assert not wd.stale(1.07)
