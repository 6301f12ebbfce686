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
_HEADER = struct.Struct("<iII")  # std_msgs/Header at the start of a message: stamp (sec, nanosec), frame_id's length
_F64 = np.dtype("<f8")


class CdrError(ValueError):
    """The bytes are not the layout this reader expects."""


class Reader:
    """A string sequence's reader (the joint names, read when they change)."""

    __slots__ = ("buf", "pos")

    def __init__(self, buf: bytes):
        if len(buf) < 4 or buf[0:2] != CDR_LE:
            raise CdrError("not little-endian plain CDR")
        self.buf = buf
        self.pos = 4

    def _align(self, n: int) -> None:
        self.pos = _aligned(self.pos, n)

    def u32(self) -> int:
        self._align(4)
        if self.pos + 4 > len(self.buf):
            raise CdrError("truncated")
        (v,) = _U32.unpack_from(self.buf, self.pos)
        self.pos += 4
        return v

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


def _after_header(buf: bytes) -> tuple[int, int, int]:
    """(sec, nanosec, the offset after the frame_id) of a message that starts with a std_msgs/Header: the
    fixed layout read in one struct call (the readers below run for every sample of the control loop)."""
    if len(buf) < 16 or buf[0:2] != CDR_LE:
        raise CdrError("not little-endian plain CDR")
    sec, nsec, n = _HEADER.unpack_from(buf, 4)
    end = 16 + n
    if n == 0 or end > len(buf):
        raise CdrError("bad string")
    return sec, nsec, end


def _aligned(pos: int, n: int) -> int:
    """``pos`` moved up to a multiple of n from the end of the encapsulation header."""
    return pos + (-(pos - 4) % n)


class NamedArrays:
    """Reads a header, an optional uint8 and a string sequence followed by float64 sequences (the layout of
    sensor_msgs/JointState and bruce_msgs/JointCommand); the names are decoded only when their bytes differ
    from the last message's (a robot's joint names do not change from one message to the next). Only the
    first ``n_arrays`` sequences are read (a reader that needs no efforts stops before them)."""

    def __init__(self, n_arrays: int, with_u8: bool):
        self.n_arrays = n_arrays
        self.with_u8 = with_u8
        self._names_raw: bytes | None = None
        self._names_start = -1  # the offset the names started at in the last message read
        self._names: list[str] = []

    def read(self, buf: bytes):
        """(sec, nanosec, mode or None, names, [arrays...])."""
        sec, nsec, pos = _after_header(buf)
        size = len(buf)
        mode = None
        if self.with_u8:
            if pos >= size:
                raise CdrError("truncated")
            mode = buf[pos]
            pos += 1
        start = pos = _aligned(pos, 4)  # the sequence's count
        known = self._names_raw
        # the names where the last message had them, byte for byte: the same (a CDR string sequence delimits
        # itself, so equal bytes from the same offset parse to the same strings and end at the same place);
        # 13 struct reads fewer per joint state
        if known is not None and start == self._names_start and buf[start:start + len(known)] == known:
            pos = start + len(known)
        else:
            r = Reader(buf)
            r.pos = start
            raw = r.strings_raw()
            if raw != known:
                r.pos = start
                self._names = r.strings()
                self._names_raw = raw
            self._names_start = start
            pos = start + len(raw)
        arrays = []
        for _ in range(self.n_arrays):
            pos = _aligned(pos, 4)
            if pos + 4 > size:
                raise CdrError("truncated")
            (n,) = _U32.unpack_from(buf, pos)
            pos += 4
            if n:
                pos = _aligned(pos, 8)
            end = pos + 8 * n
            if end > size:
                raise CdrError("truncated sequence")
            arrays.append(np.frombuffer(buf, _F64, n, pos))
            pos = end
        return sec, nsec, mode, self._names, arrays


IMU_GYRO = 8 * (4 + 9)  # the angular velocity's offset in the Imu's doubles: after the orientation and its covariance
IMU_ACCEL = IMU_GYRO + 8 * (3 + 9)  # the linear acceleration's: after the angular velocity and its covariance
IMU_DOUBLES = 4 + 9 + 3 + 9 + 3 + 9


def read_imu(buf: bytes):
    """sensor_msgs/Imu: (sec, nanosec, angular_velocity (3,), linear_acceleration (3,))."""
    sec, nsec, pos = _after_header(buf)
    pos = _aligned(pos, 8)
    if pos + 8 * IMU_DOUBLES > len(buf):
        raise CdrError("truncated")
    return sec, nsec, np.frombuffer(buf, _F64, 3, pos + IMU_GYRO), np.frombuffer(buf, _F64, 3, pos + IMU_ACCEL)


def read_foot_contacts(buf: bytes):
    """bruce_msgs/FootContacts: (sec, nanosec, (left_toe, left_heel, right_toe, right_heel))."""
    sec, nsec, pos = _after_header(buf)
    if pos + 4 > len(buf):
        raise CdrError("truncated")
    return sec, nsec, (buf[pos] != 0, buf[pos + 1] != 0, buf[pos + 2] != 0, buf[pos + 3] != 0)
