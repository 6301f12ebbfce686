"""`bruce bench wbc`: the full WBC tick (model update + QP build + solve + torques + swing IK) per
backend while walking in-process, and whether OSQP's accuracy changes the walk."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from . import machine
from .bench_sim import percentiles
from .inproc import InprocRunner

CASES = {"daqp": {"solver": "daqp"}, "osqp_eps_1e-4": {"solver": "osqp", "osqp_eps": 1e-4},
         "osqp_eps_1e-3": {"solver": "osqp", "osqp_eps": 1e-3}, "osqp_eps_1e-6": {"solver": "osqp", "osqp_eps": 1e-6}}


def walk(wbc_overrides: dict, seconds: float, params_dir=None) -> dict:
    runner = InprocRunner(params_dir, wbc_overrides=wbc_overrides)
    runner.run_until(1.0)
    runner.set_command(0.2, 0.0, 0.0)
    runner.start_walking()
    t0 = time.perf_counter()
    ref = machine.Reference()
    while runner.sim.time < 1.0 + seconds and not runner.log.fell:
        runner.tick()
        ref.tick()
    log = runner.log
    t, com = np.array(log.t), np.array(log.com)
    i0 = np.searchsorted(t, 2.5)
    v = (com[-1, 0] - com[i0, 0]) / max(t[-1] - t[i0], 1e-9)
    walking_us = log.wbc_us[len(log.wbc_us) // 4:]
    return {"wbc_tick_us": percentiles(walking_us), "fell": log.fell, "steps": runner.planner.step_count,
            "forward_velocity_mps": float(v), "max_tilt_deg": float(max(log.tilt)),
            "swing_tracking_err_m": percentiles(log.swing_err) if log.swing_err else None,
            "qp_failures": int(sum(s != 1 for s in log.qp_status)), "wall_s": time.perf_counter() - t0,
            "machine_reference_us": ref.result()}


def run(out: Path, seconds: float = 4.0, params_dir=None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    res = {}
    for name, over in CASES.items():
        print(f"[bench wbc] {name}: walking at 0.2 m/s for {seconds:.0f} s in-process ...", flush=True)
        res[name] = walk(over, seconds, params_dir)
    res["targets"] = {"wbc_tick_p99_us_fastest_backend": 400.0}
    (out / "wbc.json").write_text(json.dumps(res, indent=2))
    d, o = res["daqp"]["wbc_tick_us"], res["osqp_eps_1e-4"]["wbc_tick_us"]
    print(f"bench wbc: tick p50/p99 daqp {d['p50']:.0f}/{d['p99']:.0f} us, osqp {o['p50']:.0f}/{o['p99']:.0f} us "
          f"(target p99 < 400 us); walking v = " + ", ".join(f"{k} {v['forward_velocity_mps']:.3f}" for k, v in
                                                            res.items() if k in CASES)
          + f" m/s; daqp's {machine.summary(res['daqp']['machine_reference_us'])} -> {out / 'wbc.json'}")
    return res
