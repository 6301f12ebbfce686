"""The compiled kernels (Numba) are loaded - or compiled - by the cores' warm-ups at construction, with the
argument types of the real ticks: no kernel compiles a new signature while the robot runs. A compile at the
first tick costs seconds (0.3-1 s to load from the cache, several seconds to compile); in real time the robot
runs on stale commands meanwhile (measured: the real-time graph's first run after a kernel change fell while
the estimator compiled the read-only-array variants of its kernels that the node's CDR reader hands it)."""

import subprocess
import sys

SCRIPT = r"""
import numpy as np
from numba.core.registry import CPUDispatcher
from bruce_common import fastmath
from bruce_estimator import kernels as EK
from bruce_wbc import kernels as WK
from bruce_experiments.inproc import InprocRunner
from bruce_estimator.core import EstimatorSample

def signatures():
    return {f"{m.__name__}.{k}": len(v.signatures) for m in (fastmath, EK, WK) for k, v in vars(m).items()
            if isinstance(v, CPUDispatcher)}

runner = InprocRunner()  # constructs the estimator, the controller and the planner: their warm-ups run
before = signatures()
runner.run_until(0.5)
runner.set_command(0.2, 0.0, 0.0)
runner.start_walking()
runner.run_until(1.5)  # standing and walking ticks, swing IK included
s = runner.sim.sensors()  # and samples as the node reads them from messages: the IMU's arrays read-only views
for i, n_writable in enumerate((2, 0)):  # the joints copied into the model's order (writable), or all read-only
    arrays = [np.array(a, dtype=float) for a in (s.q, s.dq, s.gyro, s.accel)]
    for a in arrays[n_writable:]:
        a.setflags(write=False)
    runner.est.update(EstimatorSample(s.time + 0.002 * (i + 1), *arrays, s.contacts))
after = signatures()
new = {k: (before[k], after[k]) for k in after if after[k] != before[k]}
assert not runner.log.fell
print("NEW", new)
"""


def test_no_kernel_compiles_after_the_warm_ups():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    line = [x for x in out.stdout.splitlines() if x.startswith("NEW")][-1]
    assert line == "NEW {}", f"kernels compiled during the run (signatures before, after): {line}"
