"""The machine's own speed, timed beside a compute benchmark.

This machine is a virtual one: the same code runs up to twice as slow from one minute to the next (measured
in session 12: a WBC tick p50 of 180 us in one run, 340 us in another, nothing else running), and a fixed
piece of small numpy work has a p99 about 2.5 times its p50. A tick time alone therefore does not say
whether the code or the machine changed. The compute benchmarks time this fixed reference workload - small
numpy products and Python arithmetic, the kind of work a control tick does - right before and right after
their own loops, and report it beside their figures.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .bench_sim import percentiles

REFERENCE_CALLS = 2000
_PRODUCTS = 20  # 3x3 matrix-vector products and norms per call: p50 23 / p99 47-75 us here when the machine runs fast
WARM_UP_CALLS = 200  # discarded: a process's first calls run slower (measured: p50 38 us, then 23)
_A = np.array([[0.5, 0.1, 0.0], [0.0, 0.5, 0.1], [0.1, 0.0, 0.5]])


def _workload() -> float:
    x = np.ones(3)
    s = 0.0
    for _ in range(_PRODUCTS):
        x = _A.dot(x) + 0.1
        s += math.sqrt(float(x.dot(x)))
    return s


def reference_us(calls: int = REFERENCE_CALLS) -> dict:
    """p50 / p99 / max of the fixed reference workload [us]."""
    clock = time.perf_counter
    for _ in range(WARM_UP_CALLS):
        _workload()
    us = np.empty(calls)
    for i in range(calls):
        t0 = clock()
        _workload()
        us[i] = (clock() - t0) * 1e6
    return percentiles(us)


def timed(fn, *args, **kw):
    """fn's result and the reference workload's times right before and right after it."""
    before = reference_us()
    out = fn(*args, **kw)
    return out, {"before": before, "after": reference_us()}


def summary(ref: dict) -> str:
    b, a = ref["before"], ref["after"]
    return f"machine reference p50/p99 {b['p50']:.0f}/{b['p99']:.0f} before, {a['p50']:.0f}/{a['p99']:.0f} us after"
