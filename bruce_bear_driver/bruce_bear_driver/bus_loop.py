"""The bus thread, as a plain class (no rclpy): `BearDriver.cycle` at `bus_rate_hz`, the newest
reading handed to ``publish`` at `publish_rate_hz` (so the graph's control loop can run at
500 Hz while the bus runs at 1 kHz), damping on any exception.

Any exception in a cycle (or in ``publish``) ends the thread after writing damping (FAULT): it
is a bug or a dead port, not something to retry at 1 kHz. `stop()` ends and joins the thread;
the node calls it before its publishers are destroyed.
"""

from __future__ import annotations

import threading
import time

from bruce_common.timing import GapMeter


class BusLoop:
    def __init__(self, driver, lock: threading.Lock, bus_rate_hz: float, publish_rate_hz: float, publish,
                 log_error=None, clock=time.monotonic, sleep=time.sleep):
        self.driver = driver
        self.lock = lock
        self.period = 1.0 / bus_rate_hz
        self.publish_period = 1.0 / publish_rate_hz
        self.publish = publish
        self.log_error = log_error
        self.clock = clock
        self.sleep = sleep
        self.published = 0
        self.publish_gaps = GapMeter(clock)  # the longest time between two joint-state publishes
        # where a long gap goes (each the longest since the last take_stalls()): waiting for the lock the
        # command callback holds, in publish (rclpy, the GIL), and sleeping past the next cycle's time
        self.stalls = {"lock_wait_ms_max": 0.0, "publish_ms_max": 0.0, "sleep_overshoot_ms_max": 0.0}
        self.overruns = 0
        self.error: str | None = None
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self.run, name="bear-bus", daemon=True)

    def start(self) -> BusLoop:
        self.thread.start()
        return self

    def run(self, max_cycles: int | None = None) -> None:
        """The loop (the thread's body; tests call it directly with ``max_cycles``)."""
        next_t = self.clock()
        next_pub = next_t
        half = 0.5 * self.period  # a cycle this early still takes its publish slot (jitter)
        n = 0
        try:
            while not self._stop.is_set() and (max_cycles is None or n < max_cycles):
                t_lock = self.clock()
                with self.lock:
                    self._stall("lock_wait_ms_max", self.clock() - t_lock)
                    reading = self.driver.cycle()
                n += 1
                now = self.clock()
                if reading is not None and now >= next_pub - half:
                    self.publish(reading)
                    self.published += 1
                    self.publish_gaps.tick()
                    self._stall("publish_ms_max", self.clock() - now)
                    next_pub += self.publish_period
                    if next_pub < now - half:  # a stall: do not publish a burst to catch up
                        next_pub = now + self.publish_period
                next_t += self.period
                delay = next_t - self.clock()
                if delay > 0:
                    self.sleep(delay)
                    self._stall("sleep_overshoot_ms_max", self.clock() - next_t)
                else:
                    self.overruns += 1
                    next_t = self.clock()  # overrun: do not try to catch up
        except Exception as exc:  # noqa: BLE001 - any failure: damping, then report
            self.error = repr(exc)
            if self.log_error is not None:
                self.log_error(f"bus thread failed: {exc!r}; damping")
            try:
                with self.lock:
                    self.driver.fault(f"bus thread failed: {exc!r}")
            except Exception as exc2:  # noqa: BLE001 - the bus itself may be gone
                if self.log_error is not None:
                    self.log_error(f"damping after the failure could not be written: {exc2!r}")

    def _stall(self, key: str, dt_s: float) -> None:
        if 1e3 * dt_s > self.stalls[key]:
            self.stalls[key] = 1e3 * dt_s

    def take_stalls(self) -> dict:
        """The longest lock wait, publish and sleep overshoot [ms] since the last call; starts a new window."""
        out = dict(self.stalls)
        for k in self.stalls:
            self.stalls[k] = 0.0
        return out

    def stop(self, timeout_s: float) -> bool:
        """Stop and join; True if the thread has ended."""
        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout=timeout_s)
        return not self.thread.is_alive()

    @property
    def alive(self) -> bool:
        return self.thread.is_alive()
