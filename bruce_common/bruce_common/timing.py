"""Timing helpers of the nodes, no rclpy: a stall detector for /diagnostics, a stream watchdog's verdict and a
decimation gate on the robot's time."""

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


class StaleWatch:
    """A stream's watchdog as a periodic check runs it: stale when the age of its newest sample is over the
    timeout at two checks in a row. One check alone cannot tell a stream that stopped from a process that did
    not run: after this process was held up (a stall of the machine, a long callback) its first check can come
    before the samples that arrived meanwhile are taken (the executor's order), and would read the process's
    own stall as a silent stream. The second check comes after them; a stream that really stopped is declared
    stale one check period later than the timeout."""

    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s
        self.suspect = False  # the last check saw the stream over the timeout

    def reset(self) -> None:
        """Forget a suspect check (the stream is not watched meanwhile)."""
        self.suspect = False

    def stale(self, age_s: float) -> bool:
        if age_s <= self.timeout_s:
            self.suspect = False
            return False
        confirmed, self.suspect = self.suspect, True
        return confirmed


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


# The events of the control loop's trace (trace_file), one code each, whichever process marks them.
SIM_TICK, SIM_PUB, SIM_CMD = 0, 1, 2  # the sim: a tick's deadline reached (key: the deadline [ns]), its sensors
# published (key: the tick's stamp [ns]), the command stamped with it received
CTRL_IMU, CTRL_CONTACTS, CTRL_JOINTS, CTRL_CMD, CTRL_END = 10, 11, 12, 13, 14  # bruce-control: IMU, foot switches,
# joint state received (the raw callbacks' start), the command published, the tick done (its plan published)
JOB_START, JOB_END, GC_START, GC_END = 20, 21, 22, 23  # either process: a housekeeping job (key: its index),
# a garbage collection (key: the generation)
LOOP_EVENTS = {SIM_TICK: "sim_tick", SIM_PUB: "sim_sensors_published", SIM_CMD: "sim_command_received",
               CTRL_IMU: "ctrl_imu", CTRL_CONTACTS: "ctrl_contacts", CTRL_JOINTS: "ctrl_joints",
               CTRL_CMD: "ctrl_command_published", CTRL_END: "ctrl_tick_done", JOB_START: "job_start",
               JOB_END: "job_end", GC_START: "gc_start", GC_END: "gc_end"}


class EventTrace:
    """A wall-clock trace of a process's control-loop events, for finding where a latency tail comes from:
    ``mark(code, key)`` records (code, key, time.perf_counter()) into preallocated arrays (about a microsecond;
    no allocation), the last ``capacity`` events kept; ``save(path)`` writes them to an .npz with the code names.
    perf_counter is CLOCK_MONOTONIC, one clock for every process on the machine, so the traces of the sim and of
    bruce-control join on the key (a tick's stamp in ns). ``scripts/trace_latency.py`` reads them."""

    def __init__(self, names: dict = LOOP_EVENTS, capacity: int = 400_000):
        import numpy as np

        self.names = dict(names)  # code -> name
        self.code = np.zeros(capacity, np.int16)
        self.key = np.zeros(capacity, np.int64)
        self.t = np.zeros(capacity, np.float64)
        self.n = 0
        self._clock = time.perf_counter

    def mark(self, code: int, key: int = 0, t: float | None = None) -> None:
        """Event ``code`` of tick ``key`` now (or at ``t``, a perf_counter time taken earlier)."""
        i = self.n % self.t.shape[0]
        self.t[i] = self._clock() if t is None else t
        self.code[i] = code
        self.key[i] = key
        self.n += 1

    def watch_gc(self) -> None:
        """Mark every garbage collection of this process (GC_START / GC_END, key: the generation)."""
        import gc

        def on_gc(phase, info):
            self.mark(GC_START if phase == "start" else GC_END, info["generation"])
        gc.callbacks.append(on_gc)

    def save(self, path: str) -> None:
        import json

        import numpy as np

        cap = self.t.shape[0]
        order = np.arange(max(0, self.n - cap), self.n) % cap
        np.savez(path, code=self.code[order], key=self.key[order], t=self.t[order],
                 names=json.dumps({str(k): v for k, v in self.names.items()}))


class LatencyHistogram:
    """Latencies [s] of a whole run in fixed bins (``bin_s`` wide up to ``max_s``; longer ones in the last bin, the
    exact maximum kept): percentiles over every sample at a constant cost per sample, not over a recent window
    (a p99 over the last 5000 ticks of a 500 Hz loop rests on its 50 worst ticks, which one stall of the machine
    can fill)."""

    def __init__(self, bin_s: float = 1e-5, max_s: float = 0.1):
        import numpy as np

        self.bin_s = bin_s
        self.counts = np.zeros(int(round(max_s / bin_s)) + 1, np.int64)
        self.n = 0
        self.max = 0.0

    def add(self, latency_s: float) -> None:
        self.counts[min(max(int(latency_s / self.bin_s), 0), self.counts.shape[0] - 1)] += 1
        self.n += 1
        if latency_s > self.max:
            self.max = latency_s

    def percentile(self, q: float) -> float:
        """The q-th percentile [s]: the upper edge of the bin that holds it (at most ``bin_s`` high)."""
        return self.percentiles(q)[0]

    def percentiles(self, *q: float) -> list:
        """The percentiles ``q`` [s], from one pass over the bins."""
        import numpy as np

        if self.n == 0:
            return [math.nan] * len(q)
        idx = np.searchsorted(np.cumsum(self.counts), np.asarray(q) / 100.0 * self.n)
        return [min((int(i) + 1) * self.bin_s, self.max) for i in idx]

    def count_over(self, latency_s: float) -> int:
        return int(self.counts[int(latency_s / self.bin_s):].sum())


class Housekeeping:
    """A node's periodic work that is not on the control path (diagnostics, status reports): ``every(period, fn)``.

    Stand-alone (``node`` given): each job is a steady-clock timer of that node. In a control loop's process
    (no ``node``): the loop calls ``run_one(deadline)`` right after a tick's command is out, which runs the most
    overdue due job whose cost (the longest of its recent runs) fits before ``deadline``, the time the next
    tick's input is expected: at most one job per tick, in the slack of the control period. ``backstop()`` (a
    slow timer of the owner) runs the jobs more than ``grace_s`` overdue, fitting or not, for when no ticks come
    (a stalled stream is still reported) or none has the room.
    Why (real time, 500 Hz, ``scripts/trace_latency.py``): as timers, the three nodes' 1 Hz diagnostics fired
    together and, landing before a tick's sensors, held that tick's estimate back by 1.2-1.5 ms once a second."""

    COST_DECAY = 0.9  # per run: a job's cost estimate forgets a slow run (cold caches, a stall) this fast
    BACKSTOP_HZ = 4.0  # the backstop timer's rate: without ticks a report goes out grace_s + 0.25 s late at most

    def __init__(self, node=None, clock=None, grace_s: float = 0.25):
        self.node = node
        self.grace_s = grace_s
        self.clock = clock or time.perf_counter
        self.jobs: list[list] = []  # [period_s, fn, next_due, cost_s]
        self.trace = None  # an EventTrace: JOB_START / JOB_END per job run

    def every(self, period_s: float, fn) -> None:
        if self.node is not None:
            from .ros_runtime import steady_clock

            self.node.create_timer(period_s, fn, clock=steady_clock())
            return
        self.jobs.append([period_s, fn, self.clock() + period_s * (1.0 + len(self.jobs) / 8.0), 0.0])  # staggered

    def _run(self, i: int, now: float) -> None:
        job = self.jobs[i]
        job[2] += job[0]
        if job[2] <= now:  # periods missed (a stall, no room): skipped, no burst of catch-up runs
            job[2] = now + job[0]
        if self.trace is not None:
            self.trace.mark(JOB_START, i)
        job[1]()
        t = self.clock()
        if self.trace is not None:
            self.trace.mark(JOB_END, i, t)
        job[3] = max(t - now, job[3] * self.COST_DECAY)

    def run_one(self, deadline: float = math.inf) -> bool:
        """The most overdue due job that fits before ``deadline`` (a ``clock()`` time), if any (True if one ran)."""
        now = self.clock()
        best, late = -1, 0.0
        for i, job in enumerate(self.jobs):
            if now >= job[2] and now + job[3] <= deadline and now - job[2] >= late:
                best, late = i, now - job[2]
        if best < 0:
            return False
        self._run(best, now)
        return True

    def start_backstop(self, node) -> None:
        """The backstop as a steady-clock timer of ``node`` (the process's root node)."""
        from .ros_runtime import steady_clock

        node.create_timer(1.0 / self.BACKSTOP_HZ, self.backstop, clock=steady_clock())

    def backstop(self) -> None:
        """Every job overdue by more than ``grace_s`` (the ticks that would have run it did not come)."""
        now = self.clock()
        for i, job in enumerate(self.jobs):
            if now - job[2] > self.grace_s:
                self._run(i, now)


class Rolling:
    """The last ``n`` samples of a per-tick figure in a preallocated numpy ring: ``append(x)`` (no allocation) and
    ``percentiles(*q)`` (one sort of at most ``n`` values, no copy of a deque into an array first). The sort itself
    costs about 0.2 ms in the running 500 Hz graph (real time): a report that runs often should not do it."""

    def __init__(self, n: int):
        import numpy as np

        self.buf = np.zeros(n)
        self.count = 0

    def __len__(self) -> int:
        return min(self.count, self.buf.shape[0])

    def append(self, x: float) -> None:
        self.buf[self.count % self.buf.shape[0]] = x
        self.count += 1

    def percentiles(self, *q: float) -> list:
        """The percentiles ``q`` of the samples kept (NaN each when there are none)."""
        import numpy as np

        m = len(self)
        if m == 0:
            return [math.nan] * len(q)
        return [float(v) for v in np.percentile(self.buf[:m], q)]
