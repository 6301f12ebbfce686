"""Timing helpers of the nodes, no rclpy: a stall detector for /diagnostics and a decimation gate on the robot's
time."""

from __future__ import annotations

import math
import time


class GapMeter:
    """The longest gap between successive events since the last ``take()`` [s], on a monotonic clock: a stall
    detector for /diagnostics (a stream's rate hides a 60 ms hole; its longest gap does not)."""

    def __init__(self, clock=None):
        self.clock = clock or time.monotonic
        self.last: float | None = None
        self.max = 0.0

    def tick(self) -> None:
        now = self.clock()
        if self.last is not None and now - self.last > self.max:
            self.max = now - self.last
        self.last = now

    def take(self) -> float:
        """The longest gap since the previous call (0 before two events), and start a new window."""
        m, self.max = self.max, 0.0
        return m


class RateGate:
    """Decimation on the robot's time: ``due(t)`` is true once per period, at the first time on or after each
    multiple of the period (so decimated streams of several nodes share their stamps, e.g. at 10 ms)."""

    TOLERANCE_S = 1e-6  # stamps this close to a multiple count as on it (nanosecond rounding)

    def __init__(self, rate_hz: float):
        self.period = 1.0 / rate_hz
        self.next = -math.inf

    def due(self, t: float) -> bool:
        if t + self.TOLERANCE_S < self.next:
            return False
        self.next = (math.floor((t + self.TOLERANCE_S) / self.period) + 1) * self.period
        return True
