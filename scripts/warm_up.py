"""Compile the Numba kernels (cache=True: machine code beside the sources in __pycache__) with the array
types the nodes use, so that no node compiles at its first tick. Run by scripts/setup.sh; a second run
loads the cache (about a second)."""

from __future__ import annotations

import time


def main() -> int:
    t0 = time.perf_counter()
    from bruce_common import fastmath
    from bruce_estimator import kernels as est_kernels
    from bruce_experiments.inproc import InprocRunner
    from bruce_wbc import kernels as wbc_kernels

    fastmath.warm_up()
    est_kernels.warm_up()
    wbc_kernels.warm_up()
    r = InprocRunner()  # the controller's constructor runs a standing and a walking solve and an IK solve
    r.run_until(0.5)
    print(f"[setup] numba kernels compiled or loaded in {time.perf_counter() - t0:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
