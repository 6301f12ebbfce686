"""`bruce bench planner`: QP solve and planner tick per backend, and the LIPM push-recovery table."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from bruce_common.params import load_node_params

from . import machine
from .bench_sim import percentiles

DIRECTIONS = {"forward": (1, 0), "backward": (-1, 0), "left": (0, 1), "right": (0, -1)}


def _params(params_dir, **over):
    from bruce_planner.config import NODE_NAME, PLANNER_PARAMS

    path = Path(params_dir) / "planner.yaml" if params_dir else None
    return load_node_params(NODE_NAME, PLANNER_PARAMS, path, over)


def bench_ticks(solver: str, seconds: float, params_dir=None) -> dict:
    """Closed-loop LIPM walking at 0.3 m/s with pushes; replanning every 2 ms. ``planner_tick_us``: the planner's
    tick alone; ``walker_step_us``: the walker's whole step, its LIPM integration and DCM included (what this
    bench reported as the tick until session 12)."""
    from bruce_planner.lipm import LipmWalker

    walker = LipmWalker(_params(params_dir, solver=solver), com_height=0.33)
    walker.start_on_nominal((0.3, 0.0, 0.0))
    tick_us, step_us, qp_us = [], [], []
    clock = time.perf_counter
    ref = machine.Reference()
    planner_tick = walker.planner.tick

    def timed_tick(*args, **kw):  # the planner's own tick, without the walker's LIPM integration around it
        t0 = clock()
        out = planner_tick(*args, **kw)
        tick_us.append((clock() - t0) * 1e6)
        return out

    walker.planner.tick = timed_tick
    pushes = {1.0: (0.3, 0.0), 2.5: (0.0, 0.25), 4.0: (-0.3, 0.0), 5.5: (0.0, -0.25)}  # m/s velocity kicks
    while walker.t < seconds:
        kick = None
        for t_push, dv in list(pushes.items()):
            if walker.t >= t_push:
                kick = np.array(dv)
                del pushes[t_push]
        t0 = clock()
        walker.step(kick)
        step_us.append((clock() - t0) * 1e6)
        qp_us.append(walker.planner.last_qp_us)
        ref.tick()
        if not walker.viable():
            break
    return {"solver": solver, "lipm_fell": not walker.viable(), "sim_seconds": walker.t,
            "planner_tick_us": percentiles(tick_us), "walker_step_us": percentiles(step_us),
            "qp_solve_us": percentiles(qp_us),
            "qp_failures": walker.planner.qp_failures, "steps": walker.planner.step_count,
            "machine_reference_us": ref.result()}


def push_table(params_dir=None, com_height: float = 0.33) -> dict:
    from bruce_planner.lipm import max_recoverable_impulse

    base = _params(params_dir)
    table = {}
    for n in (1, 2, 3):
        for adapt in (True, False):
            over = {"n_steps": n}
            if not adapt:
                over.update(t_min=base.t_nom - 1e-6, t_max=base.t_nom + 1e-6)
            p = _params(params_dir, **over)
            key = f"N{n}_{'timing' if adapt else 'fixed_timing'}"
            table[key] = {name: round(max_recoverable_impulse(p, com_height, d), 3) for name, d in DIRECTIONS.items()}
            print(f"[bench planner] LIPM push recovery {key}: {table[key]} N s", flush=True)
    return table


def run(out: Path, seconds: float = 5.0, params_dir=None, with_push_table: bool = True) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    res = {"backends": {}}
    for solver in ("daqp", "osqp"):
        print(f"[bench planner] {solver}: closed-loop LIPM, {seconds:.0f} s at 500 Hz ...", flush=True)
        res["backends"][solver] = bench_ticks(solver, seconds, params_dir)
    res["targets"] = {"planner_tick_p99_us_fastest_backend": 100.0}
    if with_push_table:
        res["lipm_push_recovery_N_s"] = push_table(params_dir)
    (out / "planner.json").write_text(json.dumps(res, indent=2))
    d, o = res["backends"]["daqp"], res["backends"]["osqp"]
    print(f"bench planner: tick p50/p99 daqp {d['planner_tick_us']['p50']:.0f}/{d['planner_tick_us']['p99']:.0f} us "
          f"(QP {d['qp_solve_us']['p50']:.0f}/{d['qp_solve_us']['p99']:.0f}), osqp "
          f"{o['planner_tick_us']['p50']:.0f}/{o['planner_tick_us']['p99']:.0f} us "
          f"(QP {o['qp_solve_us']['p50']:.0f}/{o['qp_solve_us']['p99']:.0f}); target p99 < 100 us; daqp's walker "
          f"step with its LIPM integration {d['walker_step_us']['p50']:.0f}/{d['walker_step_us']['p99']:.0f} us; "
          f"daqp's {machine.summary(d['machine_reference_us'])} -> {out / 'planner.json'}")
    return res
