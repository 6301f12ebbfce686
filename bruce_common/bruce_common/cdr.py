"""Fast readers of the serialized (CDR) messages on the control loop's hot topics, for raw rclpy subscriptions.

rclpy's conversion of a received message into Python objects costs 15-50 us here (a RobotState 51 us,
a JointState 17 us, measured); the control loop needs a handful of numbers from each. These readers take
the XCDR1 little-endian bytes a raw subscription hands over (the 4-byte encapsulation header, then the
fields, each aligned to its size relative to the end of that header) and return numpy arrays. A message
whose layout is not what a reader expects (another encapsulation, a truncated buffer, inconsistent
lengths) raises ``CdrError``: the caller falls back to rclpy's own deserialization. Tested against
``rclpy.serialization.serialize_message`` for every message type read here.
"""

from __future__ import annotations

import struct

import numpy as np

CDR_LE = b"\x00\x01"  # encapsulation kind: plain CDR, little-endian
_U32 = struct.Struct("<I")
_I32U32 = struct.Struct("<iI")
_F64 = np.dtype("<f8")


class CdrError(ValueError):
    """The bytes are not the layout this reader expects."""


class Reader:
    __slots__ = ("buf", "pos")

    def __init__(self, buf: bytes):
        if len(buf) < 4 or buf[0:2] != CDR_LE:
            raise CdrError("not little-endian plain CDR")
        self.buf = buf
        self.pos = 4

    def _align(self, n: int) -> None:
        r = (self.pos - 4) % n
        if r:
            self.pos += n - r

    def u8(self) -> int:
        if self.pos >= len(self.buf):
            raise CdrError("truncated")
        v = self.buf[self.pos]
        self.pos += 1
        return v

    def u32(self) -> int:
        self._align(4)
        if self.pos + 4 > len(self.buf):
            raise CdrError("truncated")
        (v,) = _U32.unpack_from(self.buf, self.pos)
        self.pos += 4
        return v

    def stamp(self) -> tuple[int, int]:
        self._align(4)
        if self.pos + 8 > len(self.buf):
            raise CdrError("truncated")
        sec, nsec = _I32U32.unpack_from(self.buf, self.pos)
        self.pos += 8
        return sec, nsec

    def string(self) -> str:
        n = self.u32()
        end = self.pos + n
        if n == 0 or end > len(self.buf) or self.buf[end - 1] != 0:
            raise CdrError("bad string")
        s = self.buf[self.pos:end - 1].decode("utf-8", errors="strict")
        self.pos = end
        return s

    def skip_string(self) -> None:
        n = self.u32()
        if n == 0 or self.pos + n > len(self.buf):
            raise CdrError("bad string")
        self.pos += n

    def strings_raw(self) -> bytes:
        """A string sequence as its raw bytes (count included), for comparing with a known sequence."""
        self._align(4)
        start = self.pos
        count = self.u32()
        for _ in range(count):
            self.skip_string()
        return self.buf[start:self.pos]

    def strings(self) -> list[str]:
        return [self.string() for _ in range(self.u32())]

    def f64_seq(self) -> np.ndarray:
        n = self.u32()
        if n:
            self._align(8)
        end = self.pos + 8 * n
        if end > len(self.buf):
            raise CdrError("truncated sequence")
        a = np.frombuffer(self.buf, _F64, n, self.pos)
        self.pos = end
        return a

    def f64(self, n: int) -> np.ndarray:
        """n doubles in a row (a fixed-size array or consecutive double fields)."""
        self._align(8)
        end = self.pos + 8 * n
        if end > len(self.buf):
            raise CdrError("truncated")
        a = np.frombuffer(self.buf, _F64, n, self.pos)
        self.pos = end
        return a


class NamedArrays:
    """Reads a header, an optional uint8 and a string sequence followed by float64 sequences (the layout of
    sensor_msgs/JointState and bruce_msgs/JointCommand); the names are decoded only when their bytes differ
    from the last message's (a robot's joint names do not change from one message to the next)."""

    def __init__(self, n_arrays: int, with_u8: bool):
        self.n_arrays = n_arrays
        self.with_u8 = with_u8
        self._names_raw: bytes | None = None
        self._names_start = -1  # the offset the names started at in the last message read
        self._names: list[str] = []

    def read(self, buf: bytes):
        """(sec, nanosec, mode or None, names, [arrays...])."""
        r = Reader(buf)
        sec, nsec = r.stamp()
        r.skip_string()  # frame_id
        mode = r.u8() if self.with_u8 else None
        r._align(4)  # the sequence's count
        start = r.pos
        known = self._names_raw
        # the names where the last message had them, byte for byte: the same (a CDR string sequence delimits
        # itself, so equal bytes from the same offset parse to the same strings and end at the same place);
        # 13 struct reads fewer per joint state
        if known is not None and start == self._names_start and buf[start:start + len(known)] == known:
            r.pos = start + len(known)
        else:
            raw = r.strings_raw()
            if raw != known:
                r2 = Reader(buf)
                r2.pos = start
                self._names = r2.strings()
                self._names_raw = raw
            self._names_start = start
        arrays = [r.f64_seq() for _ in range(self.n_arrays)]
        return sec, nsec, mode, self._names, arrays


def read_imu(buf: bytes):
    """sensor_msgs/Imu: (sec, nanosec, angular_velocity (3,), linear_acceleration (3,))."""
    r = Reader(buf)
    sec, nsec = r.stamp()
    r.skip_string()  # frame_id
    d = r.f64(4 + 9 + 3 + 9 + 3 + 9)  # orientation, its covariance, angular velocity, ..., linear acceleration, ...
    return sec, nsec, d[13:16], d[25:28]


def read_foot_contacts(buf: bytes):
    """bruce_msgs/FootContacts: (sec, nanosec, (left_toe, left_heel, right_toe, right_heel))."""
    r = Reader(buf)
    sec, nsec = r.stamp()
    r.skip_string()  # frame_id
    return sec, nsec, (r.u8() != 0, r.u8() != 0, r.u8() != 0, r.u8() != 0)
