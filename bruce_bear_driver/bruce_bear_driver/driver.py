"""The BEAR bus driver core (no rclpy): start-up, the 1 kHz bulk cycle and the safety
state machine. The node (node.py) owns the thread, the topics and the parameters.

States:  INIT -> STANDBY (torques off until the first valid command) -> RUNNING
         RUNNING -> DAMPING (stale command or velocity limit; back to RUNNING on fresh commands)
         any -> FAULT (more than `max_failed_cycles` failed bulk transactions in a row: damping)
         any -> ESTOP (E-stop seen: nothing is written until released and re-armed)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from bruce_description import model as desc
from bruce_description.joint_command import MODE_DAMPING, ActuatorCommand

from .protocol import (
    ERR_ESTOP,
    MODE_DIRECT_FORCE,
    TORQUE_DAMPING,
    TORQUE_DISABLED,
    TORQUE_ENABLED,
    BearBus,
    Cfg,
    Stat,
    error_text,
)
from .transmission import Transmission

INIT, STANDBY, RUNNING, DAMPING, FAULT, ESTOP = "INIT", "STANDBY", "RUNNING", "DAMPING", "FAULT", "ESTOP"
READ_REGS = (Stat.PRESENT_POSITION, Stat.PRESENT_VELOCITY, Stat.PRESENT_IQ)
WRITE_REGS = (Stat.GOAL_POSITION, Stat.GOAL_VELOCITY, Stat.GOAL_IQ)


class StartupError(RuntimeError):
    pass


@dataclass
class JointReading:
    time: float
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray


@dataclass
class DriverStats:
    cycles: int = 0
    failed_cycles: int = 0
    consecutive_failures: int = 0
    cycle_us: list = field(default_factory=list)
    clamped_current: int = 0
    limit_events: int = 0
    damping_entries: int = 0
    state_changes: list = field(default_factory=list)  # (time, state, reason)


class BearDriver:
    def __init__(self, bus: BearBus, p: dict, clock=time.monotonic):
        self.bus = bus
        self.p = p
        self.clock = clock
        self.ids = [int(i) for i in p["motor_ids"]]
        if len(self.ids) != desc.N_JOINTS:
            raise ValueError(f"bruce_bear_driver.motor_ids: need {desc.N_JOINTS} ids, got {len(self.ids)}")
        self.tx = Transmission(p["homing_offsets"], p["torque_constant"], p["i_max"], p["i_margin"])
        self.q_min = np.asarray(p["position_min"], dtype=float)
        self.q_max = np.asarray(p["position_max"], dtype=float)
        self.v_max = float(p["velocity_max"])
        self.state, self.reason = INIT, "not started"
        self.command: ActuatorCommand | None = None
        self.command_time = -math.inf
        self.stats = DriverStats()
        self.reading: JointReading | None = None
        self._b_filt = None
        self._gains_written = None  # motor-space (kp, kd) last written
        self._kp_off = np.zeros((desc.N_JOINTS, desc.N_JOINTS))
        self._kd_off = np.zeros((desc.N_JOINTS, desc.N_JOINTS))
        self._estop_poll_next = 0.0
        self._estop_poll_idx = 0
        self.motor_info: dict = {}  # id -> {temperature, voltage, error}

    def _set(self, state: str, reason: str) -> None:
        if state != self.state:
            self.stats.state_changes.append((self.clock(), state, reason))
        self.state, self.reason = state, reason

    # start-up ---------------------------------------------------------------------------
    def startup(self, estop_wait_s: float | None = None) -> None:
        """Ping every motor, wait for a tripped E-stop, clear errors, write limits and gains,
        enter direct-force mode with torques disabled."""
        bus, p = self.bus, self.p
        for name, mid in zip(desc.JOINT_NAMES, self.ids, strict=True):
            err = None
            for _ in range(p["ping_attempts"]):
                err = bus.ping(mid)
                if err is not None:
                    break
            if err is None:
                raise StartupError(f"BEAR motor id {mid} ({name}) does not answer the ping")
            self.motor_info[mid] = {"error": err}
        wait = p["estop_wait_s"] if estop_wait_s is None else estop_wait_s
        t_end = self.clock() + wait
        while any(self.motor_info[m]["error"] & ERR_ESTOP for m in self.ids):
            self._set(ESTOP, "E-stop engaged at start-up: release it")
            if self.clock() > t_end:
                raise StartupError(f"E-stop still engaged after {wait:.1f} s at start-up")
            time.sleep(0.05)
            for mid in self.ids:
                err = bus.ping(mid)
                if err is not None:
                    self.motor_info[mid]["error"] = err
        i_lim = p["i_max"]
        for mid in self.ids:
            bus.write(mid, [(Stat.TORQUE_ENABLE, TORQUE_DISABLED)])  # clears errors
            bus.write(mid, [(Cfg.MODE, MODE_DIRECT_FORCE), (Cfg.LIMIT_I_MAX, i_lim),
                            (Cfg.WATCHDOG_TIMEOUT, int(p["motor_watchdog_us"]))], cfg=True)
        self._write_gains(np.zeros(desc.N_JOINTS), np.full(desc.N_JOINTS, p["damping_kd"]), force=True)
        got = None
        for _ in range(p["ping_attempts"]):  # start-up is not time-critical: a slow first reply is no fault
            got = bus.bulk(self.ids, READ_REGS, WRITE_REGS, [(0.0, 0.0, 0.0)] * len(self.ids))
            if got is not None:
                break
        if got is None:
            raise StartupError(f"the first bulk transaction failed {p['ping_attempts']} times")
        # goal = present position so that enabling does not jump
        self._read(got, self.clock())
        self._set(STANDBY, "torques disabled until the controller commands")

    def _write_gains(self, kp_joint, kd_joint, force: bool = False) -> None:
        kp_d, self._kp_off = self.tx.motor_gains(kp_joint)
        kd_d, self._kd_off = self.tx.motor_gains(kd_joint)
        if not force and self._gains_written is not None and (
                np.allclose(kp_d, self._gains_written[0]) and np.allclose(kd_d, self._gains_written[1])):
            return
        for k, mid in enumerate(self.ids):
            self.bus.write(mid, [(Cfg.P_FORCE, kp_d[k]), (Cfg.D_FORCE, kd_d[k])], cfg=True)
        self._gains_written = (kp_d, kd_d)

    def _enable(self, value: int) -> None:
        for mid in self.ids:
            self.bus.write(mid, [(Stat.TORQUE_ENABLE, value)])

    # commands ---------------------------------------------------------------------------
    def set_command(self, cmd: ActuatorCommand, now: float | None = None) -> None:
        self.command = cmd
        self.command_time = self.clock() if now is None else now

    def arm(self) -> bool:
        """Re-arm after an E-stop (only once it is released) or a fault."""
        if self.state in (ESTOP, FAULT):
            self._set(STANDBY, "re-armed: torques disabled until the controller commands")
            self.stats.consecutive_failures = 0
            return True
        return False

    # the cycle ----------------------------------------------------------------------------
    def cycle(self) -> JointReading | None:
        """One bus cycle: bulk read/write, safety checks. Returns the joint reading."""
        t0 = self.clock()
        p = self.p
        targets = self._targets(t0)
        if self.state == ESTOP:  # read only: nothing is written while the E-stop is engaged
            got = self.bus.bulk(self.ids, READ_REGS, (), [()] * len(self.ids))
        else:
            got = self.bus.bulk(self.ids, READ_REGS, WRITE_REGS, targets)
        self.stats.cycles += 1
        if got is None:
            self.stats.failed_cycles += 1
            self.stats.consecutive_failures += 1
            if self.stats.consecutive_failures > p["max_failed_cycles"] and self.state not in (FAULT, ESTOP):
                self._set(FAULT, f"{self.stats.consecutive_failures} bulk transactions failed in a row")
                self._enable(TORQUE_DAMPING)
            reading = None
        else:
            self.stats.consecutive_failures = 0
            reading = self._read(got, t0)
            if any(code & ERR_ESTOP for code, _ in got.values()):
                self._estop("E-stop (error bit 3) in a bulk reply")
        self._poll_estop(t0)
        if reading is not None and self.state == RUNNING and np.any(np.abs(reading.dq) > self.v_max):
            j = int(np.argmax(np.abs(reading.dq)))
            self.stats.limit_events += 1
            self._damp(f"velocity limit: {desc.JOINT_NAMES[j]} at {reading.dq[j]:.1f} rad/s")
        self.stats.cycle_us.append((self.clock() - t0) * 1e6)
        if len(self.stats.cycle_us) > 20000:
            del self.stats.cycle_us[:10000]
        return reading

    def _estop(self, why: str) -> None:
        if self.state != ESTOP:
            self._set(ESTOP, why + ": nothing is sent until released and re-armed")

    def _damp(self, why: str) -> None:
        if self.state != DAMPING:
            self.stats.damping_entries += 1
        self._set(DAMPING, why)
        self._enable(TORQUE_DAMPING)

    def _poll_estop(self, now: float) -> None:
        """At estop_poll_hz, read torque_enable of one motor (round robin): 3 = E-stop."""
        if now < self._estop_poll_next:
            return
        self._estop_poll_next = now + 1.0 / self.p["estop_poll_hz"]
        mid = self.ids[self._estop_poll_idx % len(self.ids)]
        self._estop_poll_idx += 1
        got = self.bus.read(mid, [Stat.TORQUE_ENABLE, Stat.WINDING_TEMP, Stat.INPUT_VOLTAGE])
        if got is None:
            return
        err, (te, temp, volt) = got
        self.motor_info[mid] = {"error": err, "temperature": temp, "voltage": volt, "torque_enable": te}
        estop = bool(err & ERR_ESTOP) or (int(te) == TORQUE_DAMPING and self.state in (RUNNING, STANDBY))
        if estop:
            self._estop(f"motor {mid}: torque_enable {int(te)}, errors: {error_text(err & 0x7F)}")
        elif self.state == ESTOP and not (err & ERR_ESTOP):
            self.reason = "E-stop released: re-arm to continue"
        if temp > self.p["temperature_max"] and self.state == RUNNING:
            self._damp(f"motor {mid} at {temp:.0f} C")

    def _targets(self, now: float) -> list:
        """Motor goals (position, velocity, iq) for this cycle; also runs the command watchdog."""
        hold = [(float(b), 0.0, 0.0) for b in self._b_present()]
        if self.state in (INIT, FAULT, ESTOP):
            return hold
        cmd = self.command
        fresh = cmd is not None and now - self.command_time <= self.p["command_timeout_s"]
        if not fresh or cmd.mode == MODE_DAMPING:
            if self.state == RUNNING:
                self._damp("command stale" if not fresh else "damping commanded")
            return hold
        if self.state in (STANDBY, DAMPING):
            self._enable(TORQUE_ENABLED)
            self._set(RUNNING, "following /joint_commands")
        return self._motor_goals(cmd)

    def _motor_goals(self, cmd: ActuatorCommand) -> list:
        r = self.reading
        q_ref = np.clip(cmd.q_ref, self.q_min, self.q_max)
        tau = np.array(cmd.tau_ff, dtype=float)
        if r is not None:  # beyond a limit, no feed-forward pushing further out
            out_hi, out_lo = r.q > self.q_max, r.q < self.q_min
            if np.any(out_hi | out_lo):
                self.stats.limit_events += 1
            tau[out_hi & (tau > 0)] = 0.0
            tau[out_lo & (tau < 0)] = 0.0
        self._write_gains(cmd.kp, cmd.kd)
        b_ref = self.tx.motor_position(q_ref)
        db_ref = self.tx.motor_velocity(cmd.dq_ref)
        tau_m = self.tx.motor_torque(tau)
        if r is not None:  # off-diagonal motor-space stiffness (coupled joints), exact overall
            b, db = self._b_filt, self.tx.motor_velocity(r.dq)
            tau_m = tau_m + self._kp_off @ (b_ref - b) + self._kd_off @ (db_ref - db)
        iq, n_clamped = self.tx.iq(tau_m)
        self.stats.clamped_current += n_clamped
        return [(float(b_ref[k]), float(db_ref[k]), float(iq[k])) for k in range(len(self.ids))]

    def _b_present(self) -> np.ndarray:
        return self._b_filt if self._b_filt is not None else np.zeros(len(self.ids))

    def _read(self, got: dict, now: float) -> JointReading:
        b = np.array([got[m][1][0] for m in self.ids])
        db = np.array([got[m][1][1] for m in self.ids])
        iq = np.array([got[m][1][2] for m in self.ids])
        a = self.p["encoder_filter_alpha"]
        self._b_filt = b if self._b_filt is None else a * b + (1.0 - a) * self._b_filt
        tau = self.tx.joint_torque(self.tx.motor_torque_from_iq(iq))
        self.reading = JointReading(now, self.tx.joint_position(self._b_filt), self.tx.joint_velocity(db), tau)
        for m in self.ids:
            self.motor_info.setdefault(m, {})["error"] = got[m][0]
        return self.reading

    def shutdown(self) -> None:
        """Damping, always (also after an exception). Writes need no reply."""
        try:
            self._enable(TORQUE_DAMPING)
        finally:
            self._set(DAMPING, "shut down: damping")
