"""The sensing board's serial format and reader, as plain Python (no rclpy).

Frame (little-endian), 34 bytes:
  AA 55 | LEN (=30) | SEQ u8 | t_us u32 | gyro 3 x f32 [rad/s] | accel 3 x f32 [m/s^2] |
  contacts u8 (bit 0 left toe, 1 left heel, 2 right toe, 3 right heel) | CHK
  LEN counts SEQ .. contacts; CHK = 255 - (sum(LEN .. contacts) mod 256).

`SensorFrameParser` resynchronises on the header and drops (counts) a frame whose length or
checksum is wrong; `ImuAverager` turns the board's ~1 kHz frames into messages at the publish
rate (mean gyro and accelerometer of the frames since the last message, the newest switches);
`SensorReader` is the thread that reads the port and hands each message to a callback.
"""

from __future__ import annotations

import struct
import threading
import time
from dataclasses import dataclass

import numpy as np

SENSOR_HEADER = b"\xaa\x55"
SENSOR_STRUCT = struct.Struct("<BI3f3fB")
SENSOR_LEN = SENSOR_STRUCT.size  # 30
FRAME_SIZE = len(SENSOR_HEADER) + 1 + SENSOR_LEN + 1  # 34
N_CONTACTS = 4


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
        n = FRAME_SIZE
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
            seq, t_us, gx, gy, gz, ax, ay, az, bits = SENSOR_STRUCT.unpack(body[1:])
            if self._last_seq is not None:
                self.dropped_seq += (seq - self._last_seq - 1) % 256
            self._last_seq = seq
            out.append((seq, t_us, np.array([gx, gy, gz]), np.array([ax, ay, az]),
                        np.array([bool(bits & (1 << k)) for k in range(N_CONTACTS)])))
            del self.buf[:n]


@dataclass
class ImuMessage:
    gyro: np.ndarray  # mean of the frames [rad/s]
    accel: np.ndarray  # mean of the frames [m/s^2]
    contacts: np.ndarray  # the newest frame's switches
    frames: int  # how many frames the means are over


class ImuAverager:
    """Frames in, one message per publish period out (time-based: a message is due when a frame
    arrives at or after the next slot; the slots keep their phase unless a whole period was
    missed)."""

    def __init__(self, publish_rate_hz: float):
        self.period = 1.0 / publish_rate_hz
        self._next = None
        self._reset()

    def _reset(self) -> None:
        self._gyro = np.zeros(3)
        self._accel = np.zeros(3)
        self._contacts = np.zeros(N_CONTACTS, dtype=bool)
        self._n = 0

    def add(self, gyro, accel, contacts) -> None:
        self._gyro += gyro
        self._accel += accel
        self._contacts = np.asarray(contacts, dtype=bool)
        self._n += 1

    def due(self, now: float) -> ImuMessage | None:
        """The message if one is due at ``now`` (and frames arrived since the last one)."""
        if self._n == 0:
            return None
        if self._next is not None and now < self._next:
            return None
        msg = ImuMessage(self._gyro / self._n, self._accel / self._n, self._contacts.copy(), self._n)
        self._next = now + self.period if self._next is None or now - self._next > self.period else (
            self._next + self.period)
        self._reset()
        return msg


class SensorReader:
    """The reading thread: port bytes -> frames -> averaged messages -> ``publish(msg)``.
    ``stop()`` ends and joins it (bounded by the port's read timeout); call it before the
    publisher is destroyed."""

    def __init__(self, port, publish_rate_hz: float, publish, clock=time.monotonic, log_error=None):
        self.port = port
        self.parser = SensorFrameParser()
        self.averager = ImuAverager(publish_rate_hz)
        self.publish = publish
        self.clock = clock
        self.log_error = log_error
        self.frames = 0
        self.published = 0
        self.last_frame = None
        self.error: str | None = None
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self.run, name="sensor-board", daemon=True)

    def start(self) -> SensorReader:
        self.thread.start()
        return self

    def poll(self) -> int:
        """Read what is there, publish what is due; the number of frames read."""
        data = self.port.read(max(1, self.port.in_waiting))
        if not data:
            return 0
        frames = self.parser.feed(data)
        for _seq, _t_us, gyro, accel, contacts in frames:
            self.averager.add(gyro, accel, contacts)
        if frames:
            self.frames += len(frames)
            now = self.clock()
            self.last_frame = now
            msg = self.averager.due(now)
            if msg is not None and not self._stop.is_set():
                self.publish(msg)
                self.published += 1
        return len(frames)

    def run(self) -> None:
        try:
            while not self._stop.is_set():
                self.poll()
        except Exception as exc:  # noqa: BLE001 - a dead port or a publisher gone: report, end the thread
            self.error = repr(exc)
            if self.log_error is not None and not self._stop.is_set():
                self.log_error(f"sensing-board thread failed: {exc!r}")

    def stop(self, timeout_s: float) -> bool:
        """Stop and join; True if the thread has ended."""
        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout=timeout_s)
        return not self.thread.is_alive()
