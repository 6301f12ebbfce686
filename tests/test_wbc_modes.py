"""The controller's mode state machine: every transition, and the safe reactions."""

import math

import pytest

from bruce_common.params import load_node_params
from bruce_wbc.config import NODE_NAME, WBC_PARAMS
from bruce_wbc.modes import DAMPING, FALLEN, FAULT, IDLE, STANDING, WALKING, Inputs, ModeMachine

from .conftest import PARAMS


@pytest.fixture
def machine():
    return ModeMachine(load_node_params(NODE_NAME, WBC_PARAMS, PARAMS / "wbc.yaml"))


def ok(t=0.0, **over):
    x = dict(time=t, state_valid=True, state_age=0.001, tilt=0.01, any_contact=True, com_speed=0.0,
             plan_age=0.001, qp_ok=True)
    x.update(over)
    return Inputs(**x)


def test_idle_stand_walk_stand_damping(machine):
    assert machine.step(ok()) == IDLE
    machine.request(STANDING)
    assert machine.step(ok()) == STANDING
    machine.request(WALKING)
    assert machine.step(ok()) == WALKING
    machine.request(STANDING)
    assert machine.step(ok(com_speed=0.3)) == WALKING  # mid-step and moving: keeps walking
    assert machine.step(ok(com_speed=0.3, touchdown=True)) == STANDING  # stops at the next touchdown
    machine.request(DAMPING)
    assert machine.step(ok()) == DAMPING


def test_walking_is_refused_unless_standing(machine):
    machine.request(WALKING)
    assert machine.step(ok()) == IDLE


@pytest.mark.parametrize("bad,mode,reason", [
    (dict(state_valid=False), FAULT, "invalid"),
    (dict(state_age=1.0), FAULT, "stale"),
    (dict(tilt=math.radians(50)), FALLEN, "tilt"),
    (dict(plan_age=1.0), FAULT, "plan"),
])
def test_failures_while_walking_end_in_a_damped_mode(machine, bad, mode, reason):
    machine.request(STANDING)
    machine.step(ok())
    machine.request(WALKING)
    machine.step(ok())
    assert machine.step(ok(**bad)) == mode
    assert reason in machine.reason


def test_no_contact_for_half_a_second_is_a_fall(machine):
    machine.request(STANDING)
    machine.step(ok(0.0))
    assert machine.step(ok(0.4, any_contact=False)) == STANDING
    assert machine.step(ok(0.6, any_contact=False)) == FALLEN


def test_qp_failures_are_tolerated_for_a_few_ticks_then_fault(machine):
    machine.request(STANDING)
    machine.step(ok())
    n = machine.p["qp_fail_ticks"]
    for _ in range(n):
        assert machine.step(ok(qp_ok=False)) == STANDING
    assert machine.step(ok(qp_ok=False)) == FAULT


def test_rearm_only_upright_and_with_a_valid_state(machine):
    machine.request(STANDING)
    machine.step(ok())
    machine.step(ok(tilt=1.0))
    assert machine.mode == FALLEN
    machine.request(STANDING)
    assert machine.step(ok(tilt=1.0)) == FALLEN and "not upright" in machine.reason
    machine.request(STANDING)
    assert machine.step(ok()) == STANDING


def test_the_mode_codes_are_the_messages():
    """One source per code: the cores' mode and command codes (no message import there) are the messages'."""
    from bruce_description import joint_command
    from bruce_msgs.msg import ControllerStatus, JointCommand
    from bruce_wbc import modes

    for code, name in modes.NAMES.items():
        assert getattr(ControllerStatus, f"MODE_{name}") == code, name
    assert len(modes.NAMES) == sum(1 for k in dir(ControllerStatus) if k.startswith("MODE_"))
    for name in ("MODE_DAMPING", "MODE_DIRECT_FORCE", "MODE_POSITION"):
        assert getattr(joint_command, name) == getattr(JointCommand, name), name
