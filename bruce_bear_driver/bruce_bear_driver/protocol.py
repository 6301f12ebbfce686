"""The BEAR actuator bus protocol (RS-485, little-endian), as a plain Python core.

Packets (see ../shared/reference/bear_protocol.md):
  instruction  FF FF ID LEN INST PARAM... CHK    LEN = 1 + len(params) + 1
  status       FF FF ID LEN ERR DATA... CHK      LEN = len(data) + 2
  CHK = 255 - ((ID + LEN + INST|ERR + sum(bytes)) mod 256)

`BearBus` runs transactions over any byte transport with pyserial's interface
(``write``, ``read(n)`` honouring its own short timeout, ``reset_input_buffer``).
Every wait is bounded by a deadline, a failed transaction is retried a bounded
number of times, and a partial, corrupted or left-over reply is counted and never
trusted. A ping's reply carries data (the BEAR's 4 bytes of firmware / hardware
version): any length is accepted.
"""

from __future__ import annotations

import math
import struct
import time
from dataclasses import dataclass, field

try:  # pyserial's write timeout; any transport may also raise the builtin TimeoutError
    from serial import SerialTimeoutException as _SerialTimeout
except ImportError:  # pragma: no cover - pyserial is a dependency of the nodes, not of the protocol
    class _SerialTimeout(Exception):
        pass

WRITE_TIMEOUT_ERRORS = (_SerialTimeout, TimeoutError)

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE

PING, READ_STAT, WRITE_STAT, READ_CFG, WRITE_CFG, SAVE_CFG, BULK_COMM = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x12
READ_ONLY_INSTRUCTIONS = frozenset({PING, READ_STAT, READ_CFG})


class Cfg:
    ID, MODE, BAUDRATE, HOMING_OFFSET = 0x00, 0x01, 0x02, 0x03
    P_ID, I_ID, D_ID, P_IQ, I_IQ, D_IQ = 0x04, 0x05, 0x06, 0x07, 0x08, 0x09
    P_VEL, I_VEL, D_VEL, P_POS, I_POS, D_POS = 0x0A, 0x0B, 0x0C, 0x0D, 0x0E, 0x0F
    P_FORCE, I_FORCE, D_FORCE = 0x10, 0x11, 0x12
    LIMIT_ACC_MAX, LIMIT_I_MAX, LIMIT_VEL_MAX, LIMIT_POS_MIN, LIMIT_POS_MAX = 0x13, 0x14, 0x15, 0x16, 0x17
    MIN_VOLTAGE, MAX_VOLTAGE, WATCHDOG_TIMEOUT, TEMP_LIMIT_LOW, TEMP_LIMIT_HIGH = 0x18, 0x19, 0x1A, 0x1B, 0x1C
    INTEGER = frozenset({ID, MODE, BAUDRATE, WATCHDOG_TIMEOUT})
    ALONE = frozenset({MODE, WATCHDOG_TIMEOUT})  # a multi-register write does not set these: write them alone
    COUNT = 0x1D
    NAMES = ("id", "mode", "baudrate", "homing_offset", "p_gain_id", "i_gain_id", "d_gain_id", "p_gain_iq",
             "i_gain_iq", "d_gain_iq", "p_gain_velocity", "i_gain_velocity", "d_gain_velocity", "p_gain_position",
             "i_gain_position", "d_gain_position", "p_gain_force", "i_gain_force", "d_gain_force", "limit_acc_max",
             "limit_i_max", "limit_velocity_max", "limit_position_min", "limit_position_max", "min_voltage",
             "max_voltage", "watchdog_timeout", "temp_limit_low", "temp_limit_high")


class Stat:
    TORQUE_ENABLE, HOMING_COMPLETE, GOAL_ID, GOAL_IQ, GOAL_VELOCITY, GOAL_POSITION = 0x00, 0x01, 0x02, 0x03, 0x04, 0x05
    PRESENT_ID, PRESENT_IQ, PRESENT_VELOCITY, PRESENT_POSITION = 0x06, 0x07, 0x08, 0x09
    INPUT_VOLTAGE, WINDING_TEMP, POWERSTAGE_TEMP, IC_TEMP, ERROR_STATUS, WARNING_STATUS = (
        0x0A, 0x0B, 0x0C, 0x0D, 0x0E, 0x0F)
    INTEGER = frozenset({TORQUE_ENABLE, HOMING_COMPLETE, ERROR_STATUS, WARNING_STATUS})
    GOALS = frozenset({GOAL_ID, GOAL_IQ, GOAL_VELOCITY, GOAL_POSITION})
    COUNT = 0x10
    NAMES = ("torque_enable", "homing_complete", "goal_id", "goal_iq", "goal_velocity", "goal_position",
             "present_id", "present_iq", "present_velocity", "present_position", "input_voltage",
             "winding_temperature", "powerstage_temperature", "ic_temperature", "error_status", "warning_status")


MODE_TORQUE, MODE_VELOCITY, MODE_POSITION, MODE_DIRECT_FORCE = 0, 1, 2, 3
TORQUE_DISABLED, TORQUE_ENABLED, TORQUE_CRITICAL, TORQUE_DAMPING = 0, 1, 2, 3

# error byte of every status reply (bit 7 always set: 0x80 = no error)
ERR_ALWAYS = 0x80
ERR_COMM, ERR_OVERHEAT, ERR_ABS_POSITION, ERR_ESTOP, ERR_JOINT_LIMIT, ERR_HARDWARE, ERR_INIT = (
    0x01, 0x02, 0x04, 0x08, 0x10, 0x20, 0x40)
ERR_WARNINGS = ERR_COMM | ERR_OVERHEAT  # reported, not fatal
ERR_FATAL = ERR_ABS_POSITION | ERR_HARDWARE | ERR_INIT  # start-up refuses to enable with these
ERROR_NAMES = {ERR_COMM: "communication", ERR_OVERHEAT: "overheat", ERR_ABS_POSITION: "absolute position",
               ERR_ESTOP: "watchdog/E-stop", ERR_JOINT_LIMIT: "joint limit", ERR_HARDWARE: "hardware fault",
               ERR_INIT: "initialization"}


def error_text(err: int) -> str:
    names = [n for bit, n in ERROR_NAMES.items() if err & bit]
    return ", ".join(names) if names else "ok"


def checksum(body: bytes) -> int:
    """``body`` = ID, LEN, INST/ERR and the parameter/data bytes."""
    return 255 - (sum(body) % 256)


def encode_value(reg: int, value: float, integer_regs: frozenset) -> bytes:
    return struct.pack("<I", int(value)) if reg in integer_regs else struct.pack("<f", float(value))


def decode_value(reg: int, raw: bytes, integer_regs: frozenset) -> float:
    return float(struct.unpack("<I", raw)[0]) if reg in integer_regs else struct.unpack("<f", raw)[0]


def instruction(motor_id: int, inst: int, params: bytes = b"") -> bytes:
    body = bytes((motor_id, len(params) + 2, inst)) + params
    return HEADER + body + bytes((checksum(body),))


def status_packet(motor_id: int, err: int, data: bytes = b"") -> bytes:
    body = bytes((motor_id, len(data) + 2, err)) + data
    return HEADER + body + bytes((checksum(body),))


def read_params(regs) -> bytes:
    return bytes(regs)


def write_params(pairs, integer_regs: frozenset) -> bytes:
    return b"".join(bytes((reg,)) + encode_value(reg, val, integer_regs) for reg, val in pairs)


def bulk_packet(ids, read_regs, write_regs, values) -> bytes:
    """One BULK_COMM to the broadcast id: read ``read_regs`` from every motor in ``ids`` and
    write ``values[i]`` (one per write register) to motor ``ids[i]``."""
    if len(read_regs) > 15 or len(write_regs) > 15:
        raise ValueError("at most 15 read and 15 write registers")
    params = bytearray((len(ids), (len(read_regs) << 4) | len(write_regs)))
    params += bytes(read_regs) + bytes(write_regs)
    for mid, vals in zip(ids, values, strict=True):
        params.append(mid)
        for reg, v in zip(write_regs, vals, strict=True):
            params += encode_value(reg, v, Stat.INTEGER)
    return instruction(BROADCAST_ID, BULK_COMM, bytes(params))


@dataclass
class Packet:
    motor_id: int
    code: int  # INST of an instruction, ERR of a status reply
    payload: bytes


class PacketParser:
    """Incremental parser of a byte stream into packets: resynchronises on the header,
    drops (and counts) a packet whose checksum or length is wrong."""

    MAX_LEN = 250

    def __init__(self):
        self.buf = bytearray()
        self.bad_checksum = 0
        self.bad_length = 0

    def feed(self, data: bytes) -> list[Packet]:
        self.buf += data
        out = []
        while True:
            i = self.buf.find(HEADER)
            if i < 0:
                del self.buf[:max(0, len(self.buf) - 1)]  # keep a trailing 0xFF
                return out
            if i:
                del self.buf[:i]
            if len(self.buf) < 5:
                return out
            length = self.buf[3]
            if length < 2 or length > self.MAX_LEN:
                self.bad_length += 1
                del self.buf[:1]
                continue
            end = 4 + length
            if len(self.buf) < end:
                return out
            body = bytes(self.buf[2:end - 1])
            if checksum(body) != self.buf[end - 1]:
                self.bad_checksum += 1
                del self.buf[:1]  # resync inside the bad packet
                continue
            out.append(Packet(body[0], body[2], body[3:]))
            del self.buf[:end]


@dataclass
class BusStats:
    transactions: int = 0
    failures: int = 0  # transactions that gave up after the retries
    retries: int = 0
    timeouts: int = 0  # replies that did not arrive in time
    bad_checksum: int = 0
    bad_length: int = 0
    unexpected: int = 0  # replies from the wrong id or of the wrong size
    stale: int = 0  # replies left over from an earlier transaction, dropped
    write_timeouts: int = 0  # serial writes that timed out (each one retried or given up)
    write_failures: int = 0  # packets not written before the deadline
    bytes_out: int = 0
    bytes_in: int = 0
    last_errors: dict = field(default_factory=dict)  # motor id -> last error byte


@dataclass
class PingReply:
    error: int  # the status packet's error byte
    data: bytes  # the BEAR answers with 4 bytes (firmware / hardware version); any length is accepted

    @property
    def version(self) -> int | None:
        return struct.unpack("<I", self.data[:4])[0] if len(self.data) >= 4 else None


class BusError(RuntimeError):
    pass


class BearBus:
    """Transactions on one RS-485 bus. ``transport``: a pyserial-like object.

    Writes: a serial write that times out (pyserial's ``SerialTimeoutException``, raised when the
    write blocks, and also when the calling thread was merely descheduled past ``write_timeout``
    with the data already written) is counted and retried: at least once, then while the
    transaction deadline (``timeout_s``) lasts. Nothing is known of how much of a timed-out
    packet went out, so the output buffer is discarded and the whole packet is sent again: a
    duplicated write is harmless, a truncated one fails its checksum at the BEAR and the
    transaction's own retry covers it. A packet that cannot be written makes the transaction
    fail; it never raises.

    Replies: each addressed motor answers in id order. A reply whose id does not follow the
    previous one restarts the collection: what came before it was left over from an earlier,
    timed-out transaction (it is dropped and counted, never taken for this cycle's state).
    """

    def __init__(self, transport, timeout_s: float = 0.002, retries: int = 3, clock=time.monotonic,
                 write_timeout_s: float | None = None):
        self.t = transport
        self.timeout_s = timeout_s
        self.retries = retries
        self.clock = clock
        # a timed-out write is retried at least once, then while the deadline lasts; and never more
        # often than the attempts of ``write_timeout_s`` (the transport's own bound) that fit in it
        fit = 1 if not write_timeout_s else max(1, math.ceil(timeout_s / write_timeout_s))
        self.write_attempts_max = 1 + fit
        self.parser = PacketParser()
        self.stats = BusStats()

    # low level --------------------------------------------------------------------------
    def send(self, packet: bytes) -> bool:
        """Clear the receive side and write ``packet``; False if it could not be written in time."""
        self.t.reset_input_buffer()
        self.parser.buf.clear()
        deadline = self.clock() + self.timeout_s
        attempt = 0
        while True:
            try:
                self.t.write(packet)
                self.stats.bytes_out += len(packet)
                return True
            except WRITE_TIMEOUT_ERRORS:
                self.stats.write_timeouts += 1
                attempt += 1
                reset = getattr(self.t, "reset_output_buffer", None)
                if reset is not None:
                    reset()
                if attempt >= self.write_attempts_max or (attempt > 1 and self.clock() > deadline):
                    self.stats.write_failures += 1
                    return False

    def _receive(self, ids: list, n_data: int | None) -> dict | None:
        """Replies from ``ids`` (answering in id order), each with ``n_data`` data bytes (None: any
        length), before the deadline; None if any is missing or malformed."""
        deadline = self.clock() + self.timeout_s
        rank = {mid: k for k, mid in enumerate(sorted(set(ids)))}
        got: dict = {}
        last = -1
        p = self.parser
        while len(got) < len(rank):
            if self.clock() > deadline:
                self.stats.timeouts += 1
                break
            chunk = self.t.read(max(1, self.t.in_waiting) if hasattr(self.t, "in_waiting") else 1)
            if not chunk:
                continue
            self.stats.bytes_in += len(chunk)
            for pkt in p.feed(chunk):
                k = rank.get(pkt.motor_id)
                if k is None or (n_data is not None and len(pkt.payload) != n_data):
                    self.stats.unexpected += 1
                    continue
                if k <= last:  # out of order: the replies so far were an earlier transaction's
                    self.stats.stale += len(got)
                    got = {}
                got[pkt.motor_id] = pkt
                last = k
        for mid, pkt in got.items():
            self.stats.last_errors[mid] = pkt.code
        self.stats.bad_checksum, self.stats.bad_length = p.bad_checksum, p.bad_length
        return got if len(got) == len(rank) else None

    def transact(self, packet: bytes, ids: list, n_data: int | None) -> dict | None:
        self.stats.transactions += 1
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats.retries += 1
            if not self.send(packet):
                continue
            got = self._receive(ids, n_data)
            if got is not None:
                return got
        self.stats.failures += 1
        return None

    # instructions -----------------------------------------------------------------------
    def ping(self, motor_id: int) -> PingReply | None:
        """The reply (error byte and data), or None if the motor does not answer."""
        got = self.transact(instruction(motor_id, PING), [motor_id], None)
        return None if got is None else PingReply(got[motor_id].code, got[motor_id].payload)

    def read(self, motor_id: int, regs, cfg: bool = False) -> tuple[int, list[float]] | None:
        """(error byte, values in the order asked) or None."""
        integer = Cfg.INTEGER if cfg else Stat.INTEGER
        got = self.transact(instruction(motor_id, READ_CFG if cfg else READ_STAT, read_params(regs)),
                            [motor_id], 4 * len(regs))
        if got is None:
            return None
        data = got[motor_id].payload
        return got[motor_id].code, [decode_value(r, data[4 * i:4 * i + 4], integer) for i, r in enumerate(regs)]

    def write(self, motor_id: int, pairs, cfg: bool = False) -> bool:
        """Writes get no reply; False if the packet could not be written."""
        integer = Cfg.INTEGER if cfg else Stat.INTEGER
        return self.send(instruction(motor_id, WRITE_CFG if cfg else WRITE_STAT, write_params(pairs, integer)))

    def bulk(self, ids, read_regs, write_regs, values) -> dict | None:
        """{id: (error byte, [read values])} for every motor, or None after the retries."""
        got = self.transact(bulk_packet(ids, read_regs, write_regs, values), list(ids), 4 * len(read_regs))
        if got is None:
            return None
        out = {}
        for mid, pkt in got.items():
            d = pkt.payload
            out[mid] = (pkt.code, [decode_value(r, d[4 * i:4 * i + 4], Stat.INTEGER) for i, r in enumerate(read_regs)])
        return out


def wire_time_s(n_bytes: int, baud: float) -> float:
    """8N1: 10 bits per byte."""
    return 10.0 * n_bytes / baud
