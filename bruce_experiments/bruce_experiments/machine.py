"""The machine's own speed, timed during a compute benchmark.

This machine is a virtual one: the same code runs up to twice as slow from one run to the next, and within a
run from one second to the next (measured in session 12: a WBC tick p50 of 160-170 us in two runs, 285 us in
the run between them, nothing else running; a fixed workload timed right before and right after that run
showed nothing). A tick time alone therefore does not say whether the code or the machine changed. The
compute benchmarks time a fixed reference workload - small numpy products and Python arithmetic, the kind
of work a control tick does - between their own ticks (one call every ``REFERENCE_EVERY`` ticks) and report
its percentiles beside their figures. Between the ticks of an in-process walk the reference runs slower than
alone (the walk's working set evicts its caches): p50 about 31 us between the WBC's ticks, 23 alone, when the
VM runs fast.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .bench_sim import percentiles

REFERENCE_EVERY = 5  # ticks between two reference calls
_PRODUCTS = 20  # 3x3 matrix-vector products and norms per call: p50 23 / p99 47-75 us here when the machine runs fast
WARM_UP_CALLS = 200  # discarded: a process's first calls run slower (measured: p50 38 us, then 23)
FAST_P50_US = 23.0  # the workload's p50 alone when the machine runs fast (the speed the real-time figures are for)
ALONE_CALLS = 2000  # calls timed by alone() (about 50 ms when the machine runs fast)
_A = np.array([[0.5, 0.1, 0.0], [0.0, 0.5, 0.1], [0.1, 0.0, 0.5]])


def _workload() -> float:
    x = np.ones(3)
    s = 0.0
    for _ in range(_PRODUCTS):
        x = _A.dot(x) + 0.1
        s += math.sqrt(float(x.dot(x)))
    return s


class Reference:
    """Times the reference workload every ``every`` calls of ``tick()`` (the benchmark calls it after each of
    its own ticks, outside their timing)."""

    def __init__(self, every: int = REFERENCE_EVERY):
        self.every = every
        self._n = 0
        self._us: list[float] = []
        for _ in range(WARM_UP_CALLS):
            _workload()

    def tick(self) -> None:
        self._n += 1
        if self._n % self.every:
            return
        t0 = time.perf_counter()
        _workload()
        self._us.append((time.perf_counter() - t0) * 1e6)

    def result(self) -> dict:
        """p50 / p99 / max / n of the reference calls [us]."""
        return percentiles(self._us if self._us else [math.nan])


def alone(calls: int = ALONE_CALLS) -> dict:
    """The reference workload timed alone, ``calls`` times: p50 / p99 / max / n [us], and ``slowdown``, the p50
    against FAST_P50_US (1 when the machine runs fast)."""
    for _ in range(WARM_UP_CALLS):
        _workload()
    us = []
    for _ in range(calls):
        t0 = time.perf_counter()
        _workload()
        us.append((time.perf_counter() - t0) * 1e6)
    out = percentiles(us)
    out["slowdown"] = out["p50"] / FAST_P50_US
    return out


def summary(ref: dict) -> str:
    return f"machine reference p50/p99 {ref['p50']:.0f}/{ref['p99']:.0f} us during the run"
