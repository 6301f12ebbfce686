"""`bruce calibrate`: measure the planner's velocity calibration (vel_scale, vel_offset).

Walks in-process with the calibration switched off (planned = command) at a few commands
per axis, fits measured = a + b * planned per axis by least squares and prints the
parameters that invert it: vel_scale = 1 / b, vel_offset = -a / b (put them in
params/planner.yaml). Each walk is one task of bruce_experiments.sweep (local workers, default the
cores, or a cluster by address). The whole-body robot does not walk exactly the LIPM's speed (the
paper needs such an offset too).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

# within the planner's speed limits (max_vx_backward 0.3): a plan beyond one is clamped, and the fit against the
# unclamped value read a limit as a scale (-0.4 planned walked -0.3 at most)
PLANS = {0: [(-0.3, 0.0, 0.0), (0.0, 0.0, 0.0), (0.3, 0.0, 0.0)],
         1: [(0.0, -0.2, 0.0), (0.0, 0.2, 0.0)],
         2: [(0.0, 0.0, -0.5), (0.0, 0.0, 0.5)]}


UNCALIBRATED = {"vel_scale": [1.0, 1.0, 1.0], "vel_offset": [0.0, 0.0, 0.0]}  # planned = command


def walk_velocity(cmd, duration: float) -> dict:
    """One calibration walk (a sweep task): the mean measured velocity with the calibration off."""
    from .scenario import Scenario, metrics, run_inproc

    sc = Scenario(duration=duration, commands=[(0.0, *cmd)])
    m = metrics(sc, run_inproc(sc, planner_overrides=UNCALIBRATED))
    return {"fell": m["fell"], "mean_velocity": m["mean_velocity"]}


def measure(duration: float = 5.0, progress=print, workers: int | None = None, address: str | None = None) -> dict:
    """Every walk of PLANS one sweep task (local workers, default the cores, or a cluster by address)."""
    from . import sweep

    cells = [{"cmd": list(cmd), "duration": duration} for plans in PLANS.values() for cmd in plans]
    results = iter(sweep.run(walk_velocity, cells, workers=workers, address=address, label="bruce calibrate"))
    fits = {}
    for axis, plans in PLANS.items():
        xs, ys = [], []
        for cmd in plans:
            r = next(results)
            if not r.ok:
                progress(f"  planned {cmd}: failed ({r.error}), skipped")
                continue
            m = r.value
            if m["fell"] or m["mean_velocity"] is None:
                progress(f"  planned {cmd}: fell, skipped")
                continue
            xs.append(cmd[axis])
            ys.append(m["mean_velocity"][axis])
            progress(f"  planned {cmd}: measured {[round(v, 3) for v in m['mean_velocity']]}")
        b, a = np.polyfit(xs, ys, 1)
        fits[axis] = {"a": float(a), "b": float(b), "planned": xs, "measured": ys}
    scale = [round(1.0 / fits[k]["b"], 2) for k in range(3)]
    offset = [round(-fits[k]["a"] / fits[k]["b"], 3) for k in range(3)]
    return {"fits": fits, "vel_scale": scale, "vel_offset": offset}


def run(out: Path | None = None, workers: int | None = None, address: str | None = None) -> dict:
    print("bruce calibrate: walking in-process with the calibration off (planned = command)", flush=True)
    res = measure(workers=workers, address=address)
    print(f"bruce calibrate: params/planner.yaml: vel_scale: {res['vel_scale']}  vel_offset: {res['vel_offset']}")
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "calibration.json").write_text(json.dumps(res, indent=2))
    return res
