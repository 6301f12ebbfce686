"""The joint-command contract shared by the sim node and the BEAR driver.

A ``JointCommand`` is checked here once, with plain Python/numpy inputs, so
both actuator back ends accept and reject exactly the same messages, and the
same command watchdog semantics (stale -> damping) apply to both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .model import JOINT_NAMES, N_JOINTS, TORQUE_LIMIT

MODE_DAMPING = 0
MODE_DIRECT_FORCE = 1
MODE_POSITION = 2
MODES = (MODE_DAMPING, MODE_DIRECT_FORCE, MODE_POSITION)
_INDEX = {n: i for i, n in enumerate(JOINT_NAMES)}


class CommandRejected(ValueError):
    """Why a command was not accepted."""


@dataclass
class ActuatorCommand:
    """Per-joint actuator set-points in the model's joint order."""

    mode: int = MODE_DAMPING
    q_ref: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))
    dq_ref: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))
    tau_ff: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))
    kp: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))
    kd: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))
    stamp: float = -math.inf  # time of the state it was computed from [s]


def parse_command(mode: int, names, position, velocity, effort, kp, kd, stamp: float,
                  kp_max: float, kd_max: float) -> ActuatorCommand:
    """Validate the fields of a JointCommand; raise CommandRejected with the reason."""
    if mode not in MODES:
        raise CommandRejected(f"unknown mode {mode}")
    names = list(names)
    if mode == MODE_DAMPING and not names:
        return ActuatorCommand(mode=MODE_DAMPING, stamp=stamp)
    if sorted(names) != sorted(JOINT_NAMES):
        missing = sorted(set(JOINT_NAMES) - set(names))
        extra = sorted(set(names) - set(JOINT_NAMES))
        raise CommandRejected(f"joint names do not match the robot (missing {missing}, unknown {extra})")
    order = np.fromiter((_INDEX[n] for n in names), dtype=int, count=N_JOINTS)
    arrays = {}
    for key, values in (("position", position), ("velocity", velocity), ("effort", effort),
                        ("kp", kp), ("kd", kd)):
        a = np.asarray(values, dtype=float)
        if a.shape != (N_JOINTS,):
            raise CommandRejected(f"{key} has {a.size} values, expected {N_JOINTS}")
        if not np.all(np.isfinite(a)):
            raise CommandRejected(f"{key} contains NaN or inf")
        out = np.empty(N_JOINTS)
        out[order] = a
        arrays[key] = out
    if np.any(arrays["kp"] < 0) or np.any(arrays["kp"] > kp_max):
        raise CommandRejected(f"kp outside [0, {kp_max}]")
    if np.any(arrays["kd"] < 0) or np.any(arrays["kd"] > kd_max):
        raise CommandRejected(f"kd outside [0, {kd_max}]")
    if mode == MODE_POSITION:
        arrays["effort"][:] = 0.0
    return ActuatorCommand(mode=mode, q_ref=arrays["position"], dq_ref=arrays["velocity"],
                           tau_ff=arrays["effort"], kp=arrays["kp"], kd=arrays["kd"], stamp=stamp)


def joint_torque(cmd: ActuatorCommand, q: np.ndarray, dq: np.ndarray, damping_kd: float,
                 out: np.ndarray | None = None) -> np.ndarray:
    """The BEAR's direct-force law, saturated: tau = kp (q_ref - q) + kd (dq_ref - dq) + tau_ff.
    DAMPING: tau = -damping_kd dq."""
    if out is None:
        out = np.empty(N_JOINTS)
    if cmd.mode == MODE_DAMPING:
        np.multiply(dq, -damping_kd, out=out)
    else:
        out[:] = cmd.kp * (cmd.q_ref - q) + cmd.kd * (cmd.dq_ref - dq) + cmd.tau_ff
    np.clip(out, -TORQUE_LIMIT, TORQUE_LIMIT, out=out)
    return out


class CommandWatchdog:
    """Stale-command detector: no fresh command for ``timeout`` seconds -> damping."""

    def __init__(self, timeout: float):
        if not timeout > 0:
            raise ValueError("watchdog timeout must be positive")
        self.timeout = timeout
        self.last_command_time: float | None = None
        self.trips = 0
        self._tripped = False

    def feed(self, now: float) -> None:
        self.last_command_time = now
        self._tripped = False

    def stale(self, now: float) -> bool:
        stale = self.last_command_time is None or now - self.last_command_time > self.timeout
        if stale and not self._tripped and self.last_command_time is not None:
            self.trips += 1
        self._tripped = stale and self.last_command_time is not None
        return stale
