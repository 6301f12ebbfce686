"""The controller's mode state machine (ControllerStatus.MODE_*). No rclpy.

IDLE -> STANDING (on request, with a valid estimate) -> WALKING (on request)
-> STANDING (on request, at the next touchdown); DAMPING on request;
FALLEN when the torso tilts past ``fall_tilt`` or no foot has contact for
``no_contact_timeout``; FAULT when the estimate is invalid or stale, the plan
is stale while walking (the controller first tries to finish the step and stand:
``stop_overrun`` says that failed), or the QP fails for more than ``qp_fail_ticks``
ticks in a row (the previous torques are held until then). DAMPING, FALLEN
and FAULT command damping; only an explicit STANDING request re-arms, and
only with a valid, upright estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bruce_common.params import ParamValues

IDLE, STANDING, WALKING, DAMPING, FALLEN, FAULT = range(6)
NAMES = {IDLE: "IDLE", STANDING: "STANDING", WALKING: "WALKING", DAMPING: "DAMPING", FALLEN: "FALLEN",
         FAULT: "FAULT"}
DAMPED = (IDLE, DAMPING, FALLEN, FAULT)


@dataclass
class Inputs:
    time: float
    state_valid: bool
    state_age: float  # [s]
    tilt: float  # torso tilt [rad]
    any_contact: bool
    com_speed: float  # horizontal CoM speed [m/s]
    plan_age: float  # [s], math.inf without a plan
    qp_ok: bool
    touchdown: bool = False  # a step ended this tick (both feet down for an instant)
    stop_overrun: bool = False  # stopping without a plan, and the step did not end in time


class ModeMachine:
    def __init__(self, p: ParamValues):
        self.p = p
        self.mode = IDLE
        self.reason = "waiting for a STANDING request"
        self.requested: int | None = None
        self._last_contact: float | None = None
        self._qp_fail_run = 0
        self.stop_requested = False

    def request(self, mode: int) -> tuple[bool, str]:
        if mode not in NAMES or mode in (FALLEN, FAULT, IDLE):
            return False, f"cannot request mode {mode}"
        self.requested = mode
        return True, f"{NAMES[mode]} requested"

    def step(self, x: Inputs) -> int:
        p = self.p
        if x.any_contact or self._last_contact is None:
            self._last_contact = x.time
        self._qp_fail_run = 0 if x.qp_ok else self._qp_fail_run + 1
        req, self.requested = self.requested, None
        if req == DAMPING:
            return self._go(DAMPING, "damping requested")
        active = self.mode in (STANDING, WALKING)
        if active:
            if not x.state_valid or x.state_age > p.state_timeout_s:
                return self._go(FAULT, "state estimate invalid or stale")
            if x.tilt > p.fall_tilt:
                return self._go(FALLEN, f"torso tilt {math.degrees(x.tilt):.0f} deg")
            if x.time - self._last_contact > p.no_contact_timeout:
                return self._go(FALLEN, "no stance contact")
            if self._qp_fail_run > p.qp_fail_ticks:
                return self._go(FAULT, f"QP failed {self._qp_fail_run} ticks in a row")
            if self.mode == WALKING and x.plan_age > p.plan_timeout_s:
                return self._go(FAULT, "footstep plan stale")
            if self.mode == WALKING and x.stop_overrun:
                return self._go(FAULT, "footstep plan stale and the last step did not end in time")
        if req == STANDING:
            if self.mode in DAMPED:
                if x.state_valid and x.tilt < p.rearm_tilt:
                    return self._go(STANDING, "standing")
                self.reason = "cannot stand: the estimate is invalid or the robot is not upright"
            elif self.mode == WALKING:
                self.stop_requested = True
        elif req == WALKING and self.mode == STANDING:
            return self._go(WALKING, "walking")
        if self.mode == WALKING and self.stop_requested and x.touchdown:  # both feet down: stand
            self.stop_requested = False
            return self._go(STANDING, "standing (walking stopped)")
        return self.mode

    def fault(self, reason: str) -> int:
        """An external watchdog's verdict (e.g. the node's wall-clock state watchdog)."""
        return self._go(FAULT, reason) if self.mode in (STANDING, WALKING) else self.mode

    def _go(self, mode: int, reason: str) -> int:
        self.mode, self.reason = mode, reason
        if mode != WALKING:
            self.stop_requested = False
        return mode
