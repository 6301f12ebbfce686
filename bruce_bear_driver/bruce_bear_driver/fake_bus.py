"""A simulated chain of BEAR actuators that speaks the protocol byte for byte.

`FakeBearChain.handle(bytes) -> bytes` is the whole device: it parses instruction packets,
keeps every motor's config and status registers, runs each motor's control law and answers
like the real chain (a status packet per addressed motor, none for writes). The motors move
with a simple plant (inertia + viscous friction per motor), or a `plant` object supplied by
the caller (the MuJoCo robot in `fake_robot`).

It behaves like the real BEAR where a driver can get it wrong (bear_protocol.md, Corrections):
- a ping's reply carries 4 data bytes (firmware / hardware version);
- writing torque_enable 3, a tripped E-stop or a tripped watchdog latch error bit 3 and the
  BEAR's own damping; only writing torque_enable 0 clears the latch (and not while the E-stop
  is held); writing 1 while latched does nothing;
- a multi-register config write does not set `mode` or `watchdog_timeout` (the others in it
  are written); a write of one of them alone does;
- the watchdog acts only in mode 0 (torque): enabled, and no packet for longer than
  watchdog_timeout, it trips;
- goals beyond the configured limits (|goal_velocity| > limit_velocity_max or |goal_iq| >
  limit_i_max) make the motor ignore that packet's goals (counted in `FakeMotor.ignored`);
- the registers start from what is "saved in the motor" (`SAVED_CFG`): not the robot's values,
  so a start-up that trusts them shows;
- the direct-force loop's output unit is not documented: ``force_gain_unit`` "torque" applies
  P and D in N m, "current" in A (times Kt). A driver that is right must work with either.

Fault injection (`Faults`): dropped replies, corrupted checksums, late replies, a vanished
motor, E-stop, over-temperature, mode writes ignored.

Transports: `LoopbackTransport` (in memory, for unit tests) and `PtyServer` (a pseudo-
terminal that pyserial opens like the RS-485 dongle).
"""

from __future__ import annotations

import collections
import os
import random
import struct
import threading
import time
import tty
from dataclasses import dataclass, field

import numpy as np

from .protocol import (
    BROADCAST_ID,
    BULK_COMM,
    ERR_ALWAYS,
    ERR_ESTOP,
    ERR_OVERHEAT,
    MODE_DIRECT_FORCE,
    MODE_TORQUE,
    PING,
    READ_CFG,
    READ_STAT,
    TORQUE_DAMPING,
    TORQUE_DISABLED,
    TORQUE_ENABLED,
    WRITE_CFG,
    WRITE_STAT,
    Cfg,
    PacketParser,
    Stat,
    decode_value,
    encode_value,
    status_packet,
)
from .sensor_board import SENSOR_HEADER, SENSOR_LEN, SENSOR_STRUCT

# What a motor fresh from another project has saved: deliberately not the robot's start-up values.
SAVED_CFG = {
    Cfg.MODE: MODE_TORQUE, Cfg.BAUDRATE: 8000000, Cfg.HOMING_OFFSET: 0.0,
    Cfg.P_ID: 0.5, Cfg.I_ID: 0.1, Cfg.P_IQ: 0.5, Cfg.I_IQ: 0.1, Cfg.P_VEL: 2.0, Cfg.P_POS: 30.0, Cfg.D_POS: 2.0,
    Cfg.P_FORCE: 10.0, Cfg.I_FORCE: 0.5, Cfg.D_FORCE: 1.0,
    Cfg.LIMIT_ACC_MAX: 100.0, Cfg.LIMIT_I_MAX: 10.0, Cfg.LIMIT_VEL_MAX: 10.0,
    Cfg.LIMIT_POS_MIN: -1.0, Cfg.LIMIT_POS_MAX: 1.0, Cfg.MIN_VOLTAGE: 10.0, Cfg.MAX_VOLTAGE: 26.0,
    Cfg.WATCHDOG_TIMEOUT: 0, Cfg.TEMP_LIMIT_LOW: 70.0, Cfg.TEMP_LIMIT_HIGH: 90.0,
}
FIRMWARE_VERSION = 0x00020601  # what the fake answers to a ping (4 bytes, little-endian)
FORCE_GAIN_UNITS = ("torque", "current")


@dataclass
class Faults:
    drop_rate: float = 0.0  # a reply is not sent
    corrupt_rate: float = 0.0  # a reply's checksum byte is wrong
    late_rate: float = 0.0  # a reply is delayed by late_s
    late_s: float = 0.005
    vanished: set = field(default_factory=set)  # motor ids that never answer
    estop: bool = False  # the wireless E-stop is held down
    overheat: set = field(default_factory=set)  # motor ids reporting over-temperature
    ignore_mode_writes: dict = field(default_factory=dict)  # motor id -> how many mode writes it ignores


class FakeMotor:
    def __init__(self, motor_id: int, inertia: float = 0.002, friction: float = 0.05, estop_damping: float = 1.0):
        self.cfg = [0.0] * Cfg.COUNT
        self.stat = [0.0] * Stat.COUNT
        for reg, value in SAVED_CFG.items():
            self.cfg[reg] = value
        self.cfg[Cfg.ID] = motor_id
        self.stat[Stat.INPUT_VOLTAGE] = 14.8
        self.stat[Stat.WINDING_TEMP] = self.stat[Stat.POWERSTAGE_TEMP] = self.stat[Stat.IC_TEMP] = 35.0
        self.inertia, self.friction = inertia, friction
        self.estop_damping = estop_damping  # the BEAR's own damping when latched [N m s/rad]
        self.latched = False  # error bit 3: torque_enable 3, E-stop or watchdog; cleared only by writing 0
        self.last_packet_time = 0.0
        self.ignored = 0  # goal writes ignored for being beyond the limits
        self.load = 0.0  # external torque on the output [N m] (built-in plant only)

    @property
    def pos(self) -> float:
        return self.stat[Stat.PRESENT_POSITION]

    def latch(self) -> None:
        self.latched = True
        self.stat[Stat.TORQUE_ENABLE] = TORQUE_DAMPING

    def write_torque_enable(self, value: int, estop_held: bool) -> None:
        if value == TORQUE_DAMPING:
            self.latch()
        elif value == TORQUE_DISABLED:
            if not estop_held:
                self.latched = False
                self.stat[Stat.TORQUE_ENABLE] = TORQUE_DISABLED
        elif value == TORQUE_ENABLED and not self.latched:
            self.stat[Stat.TORQUE_ENABLE] = TORQUE_ENABLED

    def write_goals(self, goals: dict) -> bool:
        """Goal registers of one packet; ignored as a whole if beyond the configured limits."""
        c = self.cfg
        if (abs(goals.get(Stat.GOAL_VELOCITY, 0.0)) > c[Cfg.LIMIT_VEL_MAX]
                or abs(goals.get(Stat.GOAL_IQ, 0.0)) > c[Cfg.LIMIT_I_MAX]):
            self.ignored += 1
            return False
        for reg, value in goals.items():
            self.stat[reg] = value
        return True

    def torque(self, kt: float, pos: float, vel: float, unit: str = "torque") -> float:
        """The actuator's output torque for its state [N m]."""
        s, c = self.stat, self.cfg
        if self.latched:
            return -self.estop_damping * vel
        if int(s[Stat.TORQUE_ENABLE]) != TORQUE_ENABLED:
            return 0.0
        mode = int(c[Cfg.MODE])
        if mode == MODE_DIRECT_FORCE:
            scale = kt if unit == "current" else 1.0
            tau = (scale * (c[Cfg.P_FORCE] * (s[Stat.GOAL_POSITION] - pos) + c[Cfg.D_FORCE] * (s[Stat.GOAL_VELOCITY]
                                                                                            - vel))
                   + kt * s[Stat.GOAL_IQ])
        elif mode == MODE_TORQUE:
            tau = kt * s[Stat.GOAL_IQ]
        else:  # velocity and position modes are not modelled
            tau = 0.0
        limit = kt * c[Cfg.LIMIT_I_MAX]
        return max(-limit, min(limit, tau))


class FakeBearChain:
    def __init__(self, ids=range(1, 11), faults: Faults | None = None, torque_constant: float = 0.35,
                 plant=None, seed: int = 0, force_gain_unit: str = "torque"):
        if force_gain_unit not in FORCE_GAIN_UNITS:
            raise ValueError(f"force_gain_unit: one of {FORCE_GAIN_UNITS}")
        self.motors = {i: FakeMotor(i) for i in ids}
        self.faults = faults or Faults()
        self.kt = torque_constant
        self.unit = force_gain_unit
        self.plant = plant
        self.parser = PacketParser()
        self.rng = random.Random(seed)
        self.lock = threading.Lock()
        self.bulk_count = 0
        self.instructions = collections.Counter()  # instruction code -> packets received
        self.bulk_writes = 0  # bulk packets that carried goals
        self.delayed: list = []  # (release time, bytes)
        self.time = 0.0  # the chain's own clock, advanced by advance() / tick() [s]

    def torque(self, m: FakeMotor, pos: float, vel: float) -> float:
        return m.torque(self.kt, pos, vel, self.unit)

    # the device ---------------------------------------------------------------------------
    def handle(self, data: bytes, now: float | None = None) -> bytes:
        out = bytearray()
        with self.lock:
            for pkt in self.parser.feed(data):
                for mid, reply in self._execute(pkt):
                    out += self._emit(mid, reply, now)
        return bytes(out)

    def _emit(self, mid: int, reply: bytes, now) -> bytes:
        f = self.faults
        if mid in f.vanished or (f.drop_rate and self.rng.random() < f.drop_rate):
            return b""
        if f.corrupt_rate and self.rng.random() < f.corrupt_rate:
            reply = reply[:-1] + bytes(((reply[-1] + 1) % 256,))
        if f.late_rate and self.rng.random() < f.late_rate:
            self.delayed.append(((now or time.monotonic()) + f.late_s, reply))
            return b""
        return reply

    def release_delayed(self, now: float) -> bytes:
        with self.lock:
            ready = [r for t, r in self.delayed if t <= now]
            self.delayed = [(t, r) for t, r in self.delayed if t > now]
        return b"".join(ready)

    def _error_byte(self, m: FakeMotor) -> int:
        err = ERR_ALWAYS
        if m.latched:
            err |= ERR_ESTOP
        if int(m.cfg[Cfg.ID]) in self.faults.overheat:
            err |= ERR_OVERHEAT
        m.stat[Stat.ERROR_STATUS] = err & 0x7F
        return err

    def _update_faults(self) -> None:
        for mid in self.faults.overheat:
            if mid in self.motors:
                self.motors[mid].stat[Stat.WINDING_TEMP] = 95.0
        if self.faults.estop:
            for m in self.motors.values():
                m.latch()

    def _execute(self, pkt):
        self.instructions[pkt.code] += 1
        self._update_faults()
        if pkt.motor_id == BROADCAST_ID and pkt.code == BULK_COMM:
            return self._bulk(pkt.payload)
        m = self.motors.get(pkt.motor_id)
        if m is None:
            return []
        m.last_packet_time = self.time
        if pkt.code in (WRITE_STAT, WRITE_CFG):
            self._write(m, pkt.code, pkt.payload)
            return []
        err = self._error_byte(m)
        if pkt.code == PING:
            return [(pkt.motor_id, status_packet(pkt.motor_id, err, struct.pack("<I", FIRMWARE_VERSION)))]
        if pkt.code in (READ_STAT, READ_CFG):
            regs, integer = (m.stat, Stat.INTEGER) if pkt.code == READ_STAT else (m.cfg, Cfg.INTEGER)
            if any(r >= len(regs) for r in pkt.payload):
                return []
            data = b"".join(encode_value(r, regs[r], integer) for r in pkt.payload)
            return [(pkt.motor_id, status_packet(pkt.motor_id, err, data))]
        return []

    def _write(self, m: FakeMotor, code: int, p: bytes) -> None:
        cfg = code == WRITE_CFG
        regs, integer = (m.cfg, Cfg.INTEGER) if cfg else (m.stat, Stat.INTEGER)
        pairs = [(p[k], decode_value(p[k], p[k + 1:k + 5], integer)) for k in range(0, len(p) - 4, 5)
                 if p[k] < len(regs)]
        goals = {}
        for reg, value in pairs:
            if cfg:
                if reg in Cfg.ALONE and len(pairs) > 1:
                    continue  # the multi-register write does not take mode or watchdog
                if reg == Cfg.MODE and self.faults.ignore_mode_writes.get(int(m.cfg[Cfg.ID]), 0) > 0:
                    self.faults.ignore_mode_writes[int(m.cfg[Cfg.ID])] -= 1
                    continue
                regs[reg] = value
            elif reg == Stat.TORQUE_ENABLE:
                m.write_torque_enable(int(value), self.faults.estop)
            elif reg in Stat.GOALS:
                goals[reg] = value
        if goals:
            m.write_goals(goals)

    def _bulk(self, p: bytes):
        n_mot, nregs = p[0], p[1]
        n_read, n_write = nregs >> 4, nregs & 0x0F
        read_regs = list(p[2:2 + n_read])
        write_regs = list(p[2 + n_read:2 + n_read + n_write])
        k = 2 + n_read + n_write
        ids = []
        if n_write:
            self.bulk_writes += 1
        for _ in range(n_mot):
            mid = p[k]
            k += 1
            goals = {}
            for reg in write_regs:
                goals[reg] = decode_value(reg, p[k:k + 4], Stat.INTEGER)
                k += 4
            m = self.motors.get(mid)
            if m is not None:
                m.last_packet_time = self.time
                if goals:
                    m.write_goals({r: v for r, v in goals.items() if r in Stat.GOALS})
            ids.append(mid)
        self.bulk_count += 1
        if self.plant is not None:
            self.plant.on_bulk(self)
        replies = []
        for mid in sorted(ids):
            m = self.motors.get(mid)
            if m is None:
                continue
            data = b"".join(encode_value(r, m.stat[r], Stat.INTEGER) for r in read_regs)
            replies.append((mid, status_packet(mid, self._error_byte(m), data)))
        return replies

    # time ---------------------------------------------------------------------------------------
    def tick(self, dt: float) -> None:
        """Advance the chain's clock; a motor in torque mode (0), enabled, that has had no packet
        for longer than its watchdog_timeout trips (latched). In other modes it has no effect."""
        self.time += dt
        for m in self.motors.values():
            wd = m.cfg[Cfg.WATCHDOG_TIMEOUT] * 1e-6
            if (wd > 0 and int(m.cfg[Cfg.MODE]) == MODE_TORQUE and int(m.stat[Stat.TORQUE_ENABLE]) == TORQUE_ENABLED
                    and self.time - m.last_packet_time > wd):
                m.latch()

    # the built-in plant -------------------------------------------------------------------------
    def advance(self, dt: float, substeps: int = 4) -> None:
        """Integrate every motor as an inertia with viscous friction (when no external plant)."""
        with self.lock:
            self.tick(dt)
            h = dt / substeps
            for m in self.motors.values():
                pos, vel = m.stat[Stat.PRESENT_POSITION], m.stat[Stat.PRESENT_VELOCITY]
                for _ in range(substeps):
                    tau = self.torque(m, pos, vel) - m.friction * vel + m.load
                    vel += h * tau / m.inertia
                    pos += h * vel
                m.stat[Stat.PRESENT_POSITION], m.stat[Stat.PRESENT_VELOCITY] = pos, vel
                m.stat[Stat.PRESENT_IQ] = self.torque(m, pos, vel) / self.kt

    def motor_state(self) -> tuple[np.ndarray, np.ndarray]:
        ids = sorted(self.motors)
        return (np.array([self.motors[i].stat[Stat.PRESENT_POSITION] for i in ids]),
                np.array([self.motors[i].stat[Stat.PRESENT_VELOCITY] for i in ids]))

    def registers(self, reg: int, cfg: bool = False) -> np.ndarray:
        """One register of every motor, in id order."""
        return np.array([(m.cfg if cfg else m.stat)[reg] for _i, m in sorted(self.motors.items())])


class LoopbackTransport:
    """pyserial-like, in memory: what is written goes to the fake, its replies are read back.
    ``advance_per_write`` integrates the built-in plant by that many seconds per bulk."""

    def __init__(self, chain: FakeBearChain, clock=time.monotonic):
        self.chain = chain
        self.rx = bytearray()
        self.clock = clock

    def write(self, data: bytes) -> int:
        self.rx += self.chain.handle(data, self.clock())
        return len(data)

    def read(self, n: int = 1) -> bytes:
        self.rx += self.chain.release_delayed(self.clock())
        out = bytes(self.rx[:n])
        del self.rx[:n]
        return out

    @property
    def in_waiting(self) -> int:
        return len(self.rx)

    def reset_input_buffer(self) -> None:
        self.rx.clear()


class PtyServer:
    """The fake chain behind a pseudo-terminal: open ``self.port`` with pyserial."""

    def __init__(self, chain: FakeBearChain, reply_delay_s: float = 0.0):
        self.chain = chain
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        tty.setraw(self.master)
        self.port = os.ttyname(self.slave)
        self.reply_delay_s = reply_delay_s
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name="fake-bear-pty", daemon=True)

    def start(self) -> PtyServer:
        self.thread.start()
        return self

    def _run(self) -> None:
        import select

        while not self._stop.is_set():
            r, _, _ = select.select([self.master], [], [], 0.001)
            now = time.monotonic()
            out = self.chain.release_delayed(now)
            if r:
                try:
                    data = os.read(self.master, 4096)
                except OSError:
                    break
                out += self.chain.handle(data, now)
            if out:
                if self.reply_delay_s:
                    time.sleep(self.reply_delay_s)
                os.write(self.master, out)

    def close(self) -> None:
        self._stop.set()
        if self.thread.is_alive():  # never started: nothing to join
            self.thread.join(timeout=1.0)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


# ------------------------------------------------------------------------------------------------
# The sensing board's side: frames in the format of `sensor_board` (parsed there).
def sensor_frame(seq: int, t_us: int, gyro, accel, contacts) -> bytes:
    bits = sum(1 << i for i, c in enumerate(contacts) if c)
    body = bytes((SENSOR_LEN,)) + SENSOR_STRUCT.pack(seq % 256, t_us % 2**32, *gyro, *accel, bits)
    return SENSOR_HEADER + body + bytes((255 - sum(body) % 256,))
