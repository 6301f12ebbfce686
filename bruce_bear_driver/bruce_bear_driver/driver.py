"""The BEAR bus driver core (no rclpy): start-up, the 1 kHz bulk cycle and the safety
state machine. The node (node.py) owns the thread, the topics and the parameters.

States:  INIT -> STANDBY (torques off until the first valid command) -> RUNNING
         RUNNING -> DAMPING (stale or damping command, velocity limit, over-temperature;
                    back to RUNNING on fresh valid commands, no re-arm needed)
         any -> FAULT (more than `max_failed_cycles` failed bulk transactions in a row, a motor
                that lost its torque enable, the bus thread failing: damping; `arm()` re-arms)
         any -> ESTOP (error bit 3 or torque_enable 3 seen: nothing is written; `arm()` writes
                torque_enable 0, which clears the BEAR's latch once the E-stop is released)

Damping design (against the real BEAR, ../shared/reference/bear_protocol.md "Corrections")
  DAMPING, FAULT and shutdown damp in mode 3 with torque left enabled: the direct-force gains
  are fixed at start-up to P = 0, I = 0, D = `damping_kd`, and damping is a set of goals,
  goal_iq = 0 and goal_velocity = 0, so the BEAR's own 2 kHz loop applies -D * velocity and no
  stiffness. The alternatives were rejected:
  - torque_enable 3 latches the E-stop protection (error bit 3) until torque_enable 0 is
    written: leaving it needs torques off first, and the driver could no longer tell its own
    damping from an operator's E-stop.
  - torque_enable 0 frees the joints: a standing robot whose controller stopped would drop at
    full speed; damping lowers it slowly, which is what a biped on its feet needs.
  The damping lives in the motors: once written it holds when the bus thread or the whole
  process is gone (the BEAR's watchdog acts only in mode 0, so nothing else would). Leaving it
  is a change of goals: fresh valid commands -> RUNNING.

Force gains (issue 21 item 5, issue 14 item 5)
  The unit of the direct-force loop's output (A or N m) is not stated in the manual and cannot
  be established from the vendor's code (BRUCE writes P 10 / D 1 once and maps its own torques
  to iq with Kt; PyBEAR's example only watches iq against its limit). It is treated as
  unknown: the force gains are written once, before enabling, never while enabled; P is 0, so
  there is no stiffness of unknown unit; the commanded stiffness and damping are evaluated
  here at the bus rate in joint space, tau = tau_ff + kp (q_ref - q) + kd (dq_ref - dq), on
  the newest (unfiltered) reading, mapped to motor torque A^T tau and sent as goal_iq =
  tau_m / Kt (a known unit). The fixed D is neutralised while RUNNING by writing goal_velocity
  = the newest measured motor velocity, so D (goal_velocity - velocity) stays near zero
  whatever its unit; it acts when the goal velocity is 0: damping. The fake chain can run
  with either unit and the tests check the commanded stiffness with both.

Limits: a goal velocity or goal iq beyond limit_velocity_max / limit_i_max makes the BEAR
ignore the command, so both are written at start-up and every goal is clamped inside them
(`velocity_margin`, `i_margin`). Position limits are enforced here (the BEAR does not in mode 3).

Start-up, as written to the bus (every wait bounded; each step for every motor, in id order):
  1. PING (up to ping_attempts); the reply's data (4 bytes on a BEAR) may have any length.
  2. E-stop wait, while a motor reports error bit 3: WRITE_STAT torque_enable 0 to it, PING it,
     at estop_poll_hz for at most estop_wait_s (the latch clears once the E-stop is released).
  3. Clear errors: WRITE_STAT torque_enable 0; PING: error bits 2/5/6 (absolute position,
     hardware, initialization) refuse the start.
  4. WRITE_CFG mode 3, alone in its packet; READ_CFG mode, must read 3 (config_attempts writes).
  5. WRITE_CFG loop gains: p/i/d gain id, p/i/d gain iq, p/i/d gain velocity, p/i/d gain position.
  6. WRITE_CFG force gains: p 0, i 0, d damping_kd.
  7. WRITE_CFG limits: limit_position_min, limit_position_max, limit_velocity_max, limit_i_max.
  8. READ_CFG of steps 5-7, compared; a motor that differs gets steps 5-7 again (config_attempts).
  9. One bulk: read present position/velocity/iq, write goals 0, 0, 0 (torques still off).
  -> STANDBY. The first valid command writes WRITE_STAT torque_enable 1 -> RUNNING.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from bruce_common.params import ParamValues
from bruce_description import model as desc
from bruce_description.joint_command import MODE_DAMPING, ActuatorCommand

from .protocol import (
    ERR_ESTOP,
    ERR_FATAL,
    MODE_DIRECT_FORCE,
    TORQUE_CRITICAL,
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
# the round-robin poll: 4 registers, so that a late poll reply (16 bytes) can never pass for a bulk one (12)
POLL_REGS = (Stat.TORQUE_ENABLE, Stat.WINDING_TEMP, Stat.POWERSTAGE_TEMP, Stat.INPUT_VOLTAGE)
LOOP_GAIN_REGS = (((Cfg.P_ID, Cfg.I_ID, Cfg.D_ID), "id_gains"), ((Cfg.P_IQ, Cfg.I_IQ, Cfg.D_IQ), "iq_gains"),
                  ((Cfg.P_VEL, Cfg.I_VEL, Cfg.D_VEL), "velocity_gains"),
                  ((Cfg.P_POS, Cfg.I_POS, Cfg.D_POS), "position_gains"))
# direct-force P and I are 0 by design (see the module docstring); D is the `damping_kd` parameter
FORCE_P, FORCE_I = 0.0, 0.0
FLOAT32_RTOL = 1e-6  # a config value read back as float32 matches what was written


class StartupError(RuntimeError):
    pass


def config_packets(p: ParamValues, k: int) -> list:
    """The config packets of start-up steps 5-7 for the k-th motor (``p``: the driver's
    parameters): [loop gains, force gains, limits], each [(register, value)]."""
    loop = [(reg, float(v)) for regs, key in LOOP_GAIN_REGS for reg, v in zip(regs, p[key], strict=True)]
    force = [(Cfg.P_FORCE, FORCE_P), (Cfg.I_FORCE, FORCE_I), (Cfg.D_FORCE, float(p.damping_kd))]
    limits = [(Cfg.LIMIT_POS_MIN, float(p.motor_position_min[k])),
              (Cfg.LIMIT_POS_MAX, float(p.motor_position_max[k])),
              (Cfg.LIMIT_VEL_MAX, float(p.motor_velocity_max)), (Cfg.LIMIT_I_MAX, float(p.i_max))]
    return [loop, force, limits]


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
    clamped_velocity: int = 0
    limit_events: int = 0
    damping_entries: int = 0
    config_rewrites: int = 0
    state_changes: list = field(default_factory=list)  # (time, state, reason)


class BearDriver:
    def __init__(self, bus: BearBus, p: ParamValues, clock=time.monotonic, sleep=time.sleep):
        self.bus = bus
        self.p = p
        self.clock = clock
        self.sleep = sleep
        self.ids = [int(i) for i in p.motor_ids]
        if len(self.ids) != desc.N_JOINTS:
            raise ValueError(f"bruce_bear_driver.motor_ids: need {desc.N_JOINTS} ids, got {len(self.ids)}")
        self.tx = Transmission(p.homing_offsets, p.torque_constant, p.i_max, p.i_margin)
        self.q_min = np.asarray(p.position_min, dtype=float)
        self.q_max = np.asarray(p.position_max, dtype=float)
        self.b_min = np.asarray(p.motor_position_min, dtype=float)
        self.b_max = np.asarray(p.motor_position_max, dtype=float)
        self.v_max = float(p.velocity_max)
        self.v_goal_limit = max(0.0, float(p.motor_velocity_max) - float(p.velocity_margin))
        self.filter_weight = float(p.encoder_filter_weight)
        self.state, self.reason = INIT, "not started"
        self.command: ActuatorCommand | None = None
        self.command_time = -math.inf
        self.stats = DriverStats()
        self.reading: JointReading | None = None
        self.raw: tuple | None = None  # newest motor-space (position, velocity, iq)
        self._filt: tuple | None = None
        self.enabled = False  # torque_enable 1 written since the last 0
        self._poll_next = 0.0
        self._poll_idx = 0
        self.motor_info: dict = {}  # id -> {error, version, temperature, voltage, torque_enable}

    def _set(self, state: str, reason: str) -> None:
        if state != self.state:
            self.stats.state_changes.append((self.clock(), state, reason))
        self.state, self.reason = state, reason

    def _name(self, mid: int) -> str:
        return f"id {mid} ({desc.JOINT_NAMES[self.ids.index(mid)]})"

    # start-up ---------------------------------------------------------------------------
    def startup(self, estop_wait_s: float | None = None) -> None:
        """The start-up sequence of the module docstring; StartupError says what failed."""
        p = self.p
        for mid in self.ids:
            reply = self._ping(mid)
            if reply is None:
                raise StartupError(f"BEAR motor {self._name(mid)} does not answer the ping")
        self._wait_estop(p.estop_wait_s if estop_wait_s is None else estop_wait_s)
        self._clear_errors()
        self._configure()
        got = None
        for _ in range(p.ping_attempts):  # start-up is not time-critical: a slow first reply is no fault
            got = self.bus.bulk(self.ids, READ_REGS, WRITE_REGS, [(0.0, 0.0, 0.0)] * len(self.ids))
            if got is not None:
                break
        if got is None:
            raise StartupError(f"the first bulk transaction failed {p.ping_attempts} times")
        self._read(got, self.clock())
        self._set(STANDBY, "torques disabled until the controller commands")

    def _ping(self, mid: int):
        reply = None
        for _ in range(self.p.ping_attempts):
            reply = self.bus.ping(mid)
            if reply is not None:
                break
        if reply is not None:
            self.motor_info.setdefault(mid, {}).update(error=reply.error, version=reply.version)
        return reply

    def _latched(self) -> list:
        return [m for m in self.ids if self.motor_info[m]["error"] & ERR_ESTOP]

    def _wait_estop(self, wait_s: float) -> None:
        """While error bit 3 is set: write torque_enable 0 (it clears the latch only once the
        E-stop is released) and ping again; bounded by ``wait_s``."""
        t_end = self.clock() + wait_s
        latched = self._latched()
        while latched:
            self._set(ESTOP, "E-stop engaged at start-up: release it")
            for mid in latched:
                self.bus.write(mid, [(Stat.TORQUE_ENABLE, TORQUE_DISABLED)])
            for mid in latched:
                self._ping(mid)
            latched = self._latched()
            if not latched:
                break
            if self.clock() >= t_end:
                raise StartupError(f"E-stop still engaged after {wait_s:.1f} s at start-up (motors {latched})")
            self.sleep(1.0 / self.p.estop_poll_hz)

    def _clear_errors(self) -> None:
        for mid in self.ids:
            self.bus.write(mid, [(Stat.TORQUE_ENABLE, TORQUE_DISABLED)])
        self.enabled = False
        for mid in self.ids:
            reply = self._ping(mid)
            if reply is None:
                raise StartupError(f"BEAR motor {self._name(mid)} stopped answering after torque_enable 0")
            if reply.error & ERR_ESTOP:
                raise StartupError(f"BEAR motor {self._name(mid)}: E-stop engaged again during start-up")
            if reply.error & ERR_FATAL:
                raise StartupError(f"BEAR motor {self._name(mid)} in error after torque_enable 0: "
                                   f"{error_text(reply.error & ERR_FATAL)}")

    def _configure(self) -> None:
        """Steps 4-8: mode alone and read back, then gains and limits, read back."""
        attempts = self.p.config_attempts
        for mid in self.ids:
            mode = None
            for _ in range(attempts):
                self.bus.write(mid, [(Cfg.MODE, MODE_DIRECT_FORCE)], cfg=True)
                got = self.bus.read(mid, [Cfg.MODE], cfg=True)
                mode = None if got is None else int(got[1][0])
                if mode == MODE_DIRECT_FORCE:
                    break
            if mode != MODE_DIRECT_FORCE:
                raise StartupError(f"BEAR motor {self._name(mid)}: mode reads back {mode} after {attempts} writes "
                                   f"of {MODE_DIRECT_FORCE}")
        packets = {mid: config_packets(self.p, k) for k, mid in enumerate(self.ids)}
        pending = list(self.ids)
        for attempt in range(attempts):
            if attempt:
                self.stats.config_rewrites += len(pending)
            for group in range(len(packets[self.ids[0]])):
                for mid in pending:
                    self.bus.write(mid, packets[mid][group], cfg=True)
            pending = [mid for mid in pending if self._config_mismatch(mid, packets[mid]) is not None]
            if not pending:
                return
        mid = pending[0]
        raise StartupError(f"BEAR motor {self._name(mid)}: config does not read back after {attempts} writes: "
                           f"{self._config_mismatch(mid, packets[mid])}")

    def _config_mismatch(self, mid: int, packets: list) -> str | None:
        pairs = [pair for packet in packets for pair in packet]
        got = self.bus.read(mid, [reg for reg, _ in pairs], cfg=True)
        if got is None:
            return "no reply to the read-back"
        bad = [f"{Cfg.NAMES[reg]} {v:g} (wrote {want:g})" for (reg, want), v in zip(pairs, got[1], strict=True)
               if not math.isclose(v, want, rel_tol=FLOAT32_RTOL, abs_tol=FLOAT32_RTOL)]
        return ", ".join(bad) if bad else None

    # commands ---------------------------------------------------------------------------
    def set_command(self, cmd: ActuatorCommand, now: float | None = None) -> None:
        self.command = cmd
        self.command_time = self.clock() if now is None else now

    def arm(self) -> bool:
        """Re-arm after an E-stop (once released) or a fault: torque_enable 0 to every motor
        (clears the BEAR's latch and its errors), every motor must answer without bit 3, the
        configuration of start-up steps 4-8 is written again (a motor may have been reset)."""
        if self.state not in (ESTOP, FAULT):
            return False
        for mid in self.ids:
            self.bus.write(mid, [(Stat.TORQUE_ENABLE, TORQUE_DISABLED)])
        self.enabled = False
        for mid in self.ids:
            if self._ping(mid) is None:
                self.reason = f"re-arm: motor {self._name(mid)} does not answer"
                return False
        latched = self._latched()
        if latched:
            self.reason = f"E-stop still engaged (motors {latched}): release it, then re-arm"
            return False
        try:
            self._configure()
        except StartupError as exc:
            self._set(FAULT, f"re-arm failed: {exc}")
            return False
        self.stats.consecutive_failures = 0
        self._set(STANDBY, "re-armed: torques disabled until the controller commands")
        return True

    # the cycle ----------------------------------------------------------------------------
    def cycle(self) -> JointReading | None:
        """One bus cycle: bulk read/write, safety checks. Returns the joint reading."""
        t0 = self.clock()
        p = self.p
        targets = self._targets(t0)
        if targets is None:  # E-stop: read only, nothing is written while it is engaged
            got = self.bus.bulk(self.ids, READ_REGS, (), [()] * len(self.ids))
        else:
            got = self.bus.bulk(self.ids, READ_REGS, WRITE_REGS, targets)
        self.stats.cycles += 1
        if got is None:
            self.stats.failed_cycles += 1
            self.stats.consecutive_failures += 1
            if self.stats.consecutive_failures > p.max_failed_cycles and self.state not in (FAULT, ESTOP):
                self.fault(f"{self.stats.consecutive_failures} bulk transactions failed in a row")
            reading = None
        else:
            self.stats.consecutive_failures = 0
            reading = self._read(got, t0)
            if any(code & ERR_ESTOP for code, _ in got.values()):
                self._estop("E-stop (error bit 3) in a bulk reply")
        self._poll(t0)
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
            self.enabled = False
            self._set(ESTOP, why + ": nothing is sent until released and re-armed")

    def _damp(self, why: str) -> None:
        """RUNNING -> DAMPING: this cycle's goals are the damping goals (torque stays enabled)."""
        if self.state != DAMPING:
            self.stats.damping_entries += 1
        self._set(DAMPING, why)

    def fault(self, why: str) -> None:
        """-> FAULT with damping written (best effort: the bus may be what failed)."""
        self._set(FAULT, why)
        self.write_damping()

    def write_damping(self) -> None:
        """Mode-3 damping outside the bulk cycle: goal_iq 0, goal_velocity 0 (goal_position the
        present one), then torque_enable 1. Writes need no reply."""
        b = self._b_present()
        for k, mid in enumerate(self.ids):
            self.bus.write(mid, [(Stat.GOAL_IQ, 0.0), (Stat.GOAL_VELOCITY, 0.0), (Stat.GOAL_POSITION, float(b[k]))])
        for mid in self.ids:
            self.bus.write(mid, [(Stat.TORQUE_ENABLE, TORQUE_ENABLED)])
        self.enabled = True

    def _enable(self) -> None:
        for mid in self.ids:
            self.bus.write(mid, [(Stat.TORQUE_ENABLE, TORQUE_ENABLED)])
        self.enabled = True

    def _poll(self, now: float) -> None:
        """At estop_poll_hz, read torque_enable, temperatures and voltage of one motor (round
        robin): 3 (or error bit 3) = E-stop; a motor no longer enabled while it should be = FAULT."""
        if now < self._poll_next:
            return
        self._poll_next = now + 1.0 / self.p.estop_poll_hz
        mid = self.ids[self._poll_idx % len(self.ids)]
        self._poll_idx += 1
        got = self.bus.read(mid, POLL_REGS)
        if got is None:
            return
        err, (te, temp, temp_stage, volt) = got
        te = int(te)
        self.motor_info.setdefault(mid, {}).update(error=err, temperature=temp, powerstage_temperature=temp_stage,
                                                   voltage=volt, torque_enable=te)
        if err & ERR_ESTOP or te == TORQUE_DAMPING:
            self._estop(f"motor {mid}: torque_enable {te}, errors: {error_text(err & 0x7F)}")
        elif self.state != ESTOP and te == TORQUE_CRITICAL:
            self.fault(f"motor {mid}: torque_enable {te} (critical error), errors: {error_text(err & 0x7F)}")
        elif self.state in (RUNNING, DAMPING) and te != TORQUE_ENABLED:
            self.fault(f"motor {mid}: torque_enable {te} while enabled (reset or brown-out?)")
        if temp > self.p.temperature_max and self.state == RUNNING:
            self._damp(f"motor {mid} at {temp:.0f} C")

    def _targets(self, now: float) -> list | None:
        """Motor goals (position, velocity, iq) for this cycle, None = write nothing; also runs
        the command watchdog and the RUNNING <-> DAMPING transitions."""
        if self.state in (INIT, ESTOP):
            return None
        cmd = self.command
        fresh = cmd is not None and now - self.command_time <= self.p.command_timeout_s
        active = fresh and cmd.mode != MODE_DAMPING
        if self.state == RUNNING and not active:
            self._damp("command stale" if not fresh else "damping commanded")
        elif self.state in (STANDBY, DAMPING) and active:
            if not self.enabled:
                self._enable()
            self._set(RUNNING, "following /joint_commands")
        if self.state == RUNNING:
            return self._motor_goals(cmd)
        return self._damping_goals()

    def _damping_goals(self) -> list:
        return [(float(b), 0.0, 0.0) for b in self._b_present()]

    def _motor_goals(self, cmd: ActuatorCommand) -> list:
        b, db, _iq = self.raw
        q, dq = self.tx.joint_position(b), self.tx.joint_velocity(db)
        q_ref = np.clip(cmd.q_ref, self.q_min, self.q_max)
        tau = np.array(cmd.tau_ff, dtype=float)
        out_hi, out_lo = q > self.q_max, q < self.q_min  # beyond a limit, no feed-forward pushing further out
        if np.any(out_hi | out_lo):
            self.stats.limit_events += 1
        tau[out_hi & (tau > 0)] = 0.0
        tau[out_lo & (tau < 0)] = 0.0
        tau += cmd.kp * (q_ref - q) + cmd.kd * (cmd.dq_ref - dq)
        iq, n_clamped = self.tx.iq(self.tx.motor_torque(tau))
        self.stats.clamped_current += n_clamped
        b_ref = np.clip(self.tx.motor_position(q_ref), self.b_min, self.b_max)
        v_goal = np.clip(db, -self.v_goal_limit, self.v_goal_limit)  # the BEAR's D term ~ 0 (module docstring)
        self.stats.clamped_velocity += int(np.count_nonzero(v_goal != db))
        return [(float(b_ref[k]), float(v_goal[k]), float(iq[k])) for k in range(len(self.ids))]

    def _b_present(self) -> np.ndarray:
        b = self.raw[0] if self.raw is not None else np.zeros(len(self.ids))
        return np.clip(b, self.b_min, self.b_max)

    def _read(self, got: dict, now: float) -> JointReading:
        raw = tuple(np.array([got[m][1][i] for m in self.ids]) for i in range(len(READ_REGS)))
        w = self.filter_weight
        if self._filt is None:
            self._filt = tuple(x.copy() for x in raw)
        else:  # the vendor's filter: w = weight of the previous value, on position, velocity and iq
            self._filt = tuple(w * f + (1.0 - w) * x for f, x in zip(self._filt, raw, strict=True))
        self.raw = raw
        b, db, iq = self._filt
        tau = self.tx.joint_torque(self.tx.motor_torque_from_iq(iq))
        self.reading = JointReading(now, self.tx.joint_position(b), self.tx.joint_velocity(db), tau)
        for m in self.ids:
            self.motor_info.setdefault(m, {})["error"] = got[m][0]
        return self.reading

    def shutdown(self) -> None:
        """Damping (mode 3, torque enabled), always, also after an exception; nothing is written
        while the E-stop is engaged (the motors damp on their own then)."""
        if self.state == ESTOP:
            self.reason = "shut down in E-stop: nothing written"
            return
        try:
            self.write_damping()
        finally:
            self._set(DAMPING, "shut down: damping")
