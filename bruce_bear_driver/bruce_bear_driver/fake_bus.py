"""A simulated chain of BEAR actuators that speaks the protocol byte for byte.

`FakeBearChain.handle(bytes) -> bytes` is the whole device: it parses instruction packets,
keeps every motor's config and status registers, runs each motor's direct-force law and
answers like the real chain (a status packet per addressed motor, none for writes). The
motors move with a simple plant (inertia + viscous friction per motor), or a `plant` object
supplied by the caller (the MuJoCo robot in `fake_robot`).

Fault injection (`Faults`): dropped replies, corrupted checksums, late replies, a vanished
motor, E-stop, over-temperature.

Transports: `LoopbackTransport` (in memory, for unit tests) and `PtyServer` (a pseudo-
terminal that pyserial opens like the RS-485 dongle).
"""

from __future__ import annotations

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
    PING,
    READ_CFG,
    READ_STAT,
    TORQUE_DAMPING,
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


@dataclass
class Faults:
    drop_rate: float = 0.0  # a reply is not sent
    corrupt_rate: float = 0.0  # a reply's checksum byte is wrong
    late_rate: float = 0.0  # a reply is delayed by late_s
    late_s: float = 0.005
    vanished: set = field(default_factory=set)  # motor ids that never answer
    estop: bool = False  # the wireless E-stop is tripped
    overheat: set = field(default_factory=set)  # motor ids reporting over-temperature


class FakeMotor:
    def __init__(self, motor_id: int, inertia: float = 0.002, friction: float = 0.05, damping_kd: float = 1.0):
        self.cfg = [0.0] * Cfg.COUNT
        self.stat = [0.0] * Stat.COUNT
        self.cfg[Cfg.ID] = motor_id
        self.cfg[Cfg.LIMIT_I_MAX] = 30.0
        self.stat[Stat.INPUT_VOLTAGE] = 14.8
        self.stat[Stat.WINDING_TEMP] = self.stat[Stat.POWERSTAGE_TEMP] = self.stat[Stat.IC_TEMP] = 35.0
        self.inertia, self.friction, self.damping_kd = inertia, friction, damping_kd
        self.error = ERR_ALWAYS

    @property
    def pos(self) -> float:
        return self.stat[Stat.PRESENT_POSITION]

    def torque(self, kt: float, pos: float, vel: float) -> float:
        """The actuator's output torque for its state: the direct-force law when enabled."""
        s, c = self.stat, self.cfg
        te = int(s[Stat.TORQUE_ENABLE])
        if te == TORQUE_DAMPING:
            return -self.damping_kd * vel
        if te != TORQUE_ENABLED or int(c[Cfg.MODE]) != 3:
            return 0.0
        iq = max(-c[Cfg.LIMIT_I_MAX], min(c[Cfg.LIMIT_I_MAX], s[Stat.GOAL_IQ]))
        return (c[Cfg.P_FORCE] * (s[Stat.GOAL_POSITION] - pos) + c[Cfg.D_FORCE] * (s[Stat.GOAL_VELOCITY] - vel)
                + kt * iq)


class FakeBearChain:
    def __init__(self, ids=range(1, 11), faults: Faults | None = None, torque_constant: float = 0.35,
                 plant=None, seed: int = 0):
        self.motors = {i: FakeMotor(i) for i in ids}
        self.faults = faults or Faults()
        self.kt = torque_constant
        self.plant = plant
        self.parser = PacketParser()
        self.rng = random.Random(seed)
        self.lock = threading.Lock()
        self.bulk_count = 0
        self.delayed: list = []  # (release time, bytes)
        self.last_bulk_time = None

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
        if self.faults.estop:
            err |= ERR_ESTOP
        if int(m.cfg[Cfg.ID]) in self.faults.overheat:
            err |= ERR_OVERHEAT
        return err

    def _execute(self, pkt):
        for mid in self.faults.overheat:
            if mid in self.motors:
                self.motors[mid].stat[Stat.WINDING_TEMP] = 95.0
        if self.faults.estop:
            for m in self.motors.values():
                m.stat[Stat.TORQUE_ENABLE] = TORQUE_DAMPING
        if pkt.motor_id == BROADCAST_ID and pkt.code == BULK_COMM:
            return self._bulk(pkt.payload)
        m = self.motors.get(pkt.motor_id)
        if m is None:
            return []
        err = self._error_byte(m)
        if pkt.code == PING:
            return [(pkt.motor_id, status_packet(pkt.motor_id, err))]
        if pkt.code in (READ_STAT, READ_CFG):
            regs, integer = (m.stat, Stat.INTEGER) if pkt.code == READ_STAT else (m.cfg, Cfg.INTEGER)
            data = b"".join(encode_value(r, regs[r], integer) for r in pkt.payload if r < len(regs))
            return [(pkt.motor_id, status_packet(pkt.motor_id, err, data))]
        if pkt.code in (WRITE_STAT, WRITE_CFG):
            regs, integer = (m.stat, Stat.INTEGER) if pkt.code == WRITE_STAT else (m.cfg, Cfg.INTEGER)
            p = pkt.payload
            for k in range(0, len(p) - 4, 5):
                reg = p[k]
                if reg < len(regs):
                    value = decode_value(reg, p[k + 1:k + 5], integer)
                    if regs is m.stat and reg == Stat.TORQUE_ENABLE and self.faults.estop:
                        value = TORQUE_DAMPING  # the E-stop wins
                    regs[reg] = value
            return []
        return []

    def _bulk(self, p: bytes):
        n_mot, nregs = p[0], p[1]
        n_read, n_write = nregs >> 4, nregs & 0x0F
        read_regs = list(p[2:2 + n_read])
        write_regs = list(p[2 + n_read:2 + n_read + n_write])
        k = 2 + n_read + n_write
        ids = []
        for _ in range(n_mot):
            mid = p[k]
            k += 1
            m = self.motors.get(mid)
            for reg in write_regs:
                if m is not None:
                    m.stat[reg] = decode_value(reg, p[k:k + 4], Stat.INTEGER)
                k += 4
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

    # the built-in plant -------------------------------------------------------------------------
    def advance(self, dt: float, substeps: int = 4) -> None:
        """Integrate every motor as an inertia with viscous friction (when no external plant)."""
        with self.lock:
            h = dt / substeps
            for m in self.motors.values():
                pos, vel = m.stat[Stat.PRESENT_POSITION], m.stat[Stat.PRESENT_VELOCITY]
                for _ in range(substeps):
                    tau = m.torque(self.kt, pos, vel) - m.friction * vel
                    vel += h * tau / m.inertia
                    pos += h * vel
                m.stat[Stat.PRESENT_POSITION], m.stat[Stat.PRESENT_VELOCITY] = pos, vel
                m.stat[Stat.PRESENT_IQ] = m.torque(self.kt, pos, vel) / self.kt

    def motor_state(self) -> tuple[np.ndarray, np.ndarray]:
        ids = sorted(self.motors)
        return (np.array([self.motors[i].stat[Stat.PRESENT_POSITION] for i in ids]),
                np.array([self.motors[i].stat[Stat.PRESENT_VELOCITY] for i in ids]))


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
        self.thread.join(timeout=1.0)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


# ------------------------------------------------------------------------------------------------
# The sensing board: IMU and foot switches over USB serial, a small framed binary format.
#   AA 55 | LEN (=30) | SEQ u8 | t_us u32 | gyro 3 x f32 [rad/s] | accel 3 x f32 [m/s^2] |
#   contacts u8 (bit 0 left toe, 1 left heel, 2 right toe, 3 right heel) | CHK
#   LEN counts SEQ .. contacts; CHK = 255 - (sum(LEN .. contacts) mod 256). Little-endian.
SENSOR_HEADER = b"\xaa\x55"
_SENSOR_BODY = struct.Struct("<BI3f3fB")
SENSOR_LEN = _SENSOR_BODY.size  # 30


def sensor_frame(seq: int, t_us: int, gyro, accel, contacts) -> bytes:
    bits = sum(1 << i for i, c in enumerate(contacts) if c)
    body = bytes((SENSOR_LEN,)) + _SENSOR_BODY.pack(seq % 256, t_us % 2**32, *gyro, *accel, bits)
    return SENSOR_HEADER + body + bytes((255 - sum(body) % 256,))


class SensorFrameParser:
    def __init__(self):
        self.buf = bytearray()
        self.bad_checksum = 0
        self.dropped_seq = 0
        self._last_seq = None

    def feed(self, data: bytes) -> list[tuple]:
        """[(seq, t_us, gyro (3,), accel (3,), contacts bool[4])]"""
        self.buf += data
        out = []
        n = 2 + 1 + SENSOR_LEN + 1
        while True:
            i = self.buf.find(SENSOR_HEADER)
            if i < 0:
                del self.buf[:max(0, len(self.buf) - 1)]
                return out
            del self.buf[:i]
            if len(self.buf) < n:
                return out
            body = bytes(self.buf[2:n - 1])
            if body[0] != SENSOR_LEN or 255 - sum(body) % 256 != self.buf[n - 1]:
                self.bad_checksum += 1
                del self.buf[:1]
                continue
            seq, t_us, gx, gy, gz, ax, ay, az, bits = _SENSOR_BODY.unpack(body[1:])
            if self._last_seq is not None:
                self.dropped_seq += (seq - self._last_seq - 1) % 256
            self._last_seq = seq
            out.append((seq, t_us, np.array([gx, gy, gz]), np.array([ax, ay, az]),
                        np.array([bool(bits & (1 << k)) for k in range(4)])))
            del self.buf[:n]
