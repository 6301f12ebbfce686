#!/usr/bin/env python3
"""Where the adapted step duration T* goes after a push, in the planner's own model (in-process, the ideal LIPM
walker under the same planner, no robot).

Issue 16 asks that T* move towards t_min and t_max when the robot is pushed, as in the paper's Fig. 4. This
pushes the LIPM walker (0.3 m/s, a 0.1 s push as `bruce bench robustness` gives it) in 8 directions, at 5 phases
of the step and with 8 impulses, and records the shortest and the longest T* the planner asks in the 0.6 s after
the push, for Table I's timing weight w_eta and for lighter ones. What the walker does not do, the robot walking
the same plan will not do either.

  python scripts/lipm_tstar.py [--out bench_out/lipm_tstar]  -> DIR/lipm_tstar.json, DIR/lipm_tstar.png
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

DIRECTIONS = tuple(45.0 * k for k in range(8))
PHASES = (0.0, 0.2, 0.4, 0.6, 0.8)
IMPULSES = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0)  # [N s]
W_ETAS = (0.1, 0.01, 0.001)  # Table I's 0.1, then lighter
WATCH_S = 0.6  # after the push [s]
STEPS_BEFORE_PUSH = 5  # nominal steps before the pushed one (the walker starts on its right foot: a left stance)
BOUND_TOL_S = 1e-3  # T* this close to t_max counts as at the bound (gaitdiag's)


def tstar_after_push(p, height: float, direction_deg: float, phase: float, impulse: float) -> tuple:
    """(shortest T*, longest T*, survived) in the WATCH_S after the push."""
    import numpy as np

    from bruce_experiments import bench_robustness as br
    from bruce_planner.lipm import LipmWalker

    w = LipmWalker(p, height)
    w.start_on_nominal((br.WALK_SPEED, 0.0, 0.0))
    a = math.radians(direction_deg)
    t_push = (STEPS_BEFORE_PUSH + phase) * p.t_nom
    pushed, ts = False, []
    while w.t < t_push + WATCH_S:
        if not pushed and w.t >= t_push - 1e-12:
            w.push(impulse * np.array([math.cos(a), math.sin(a)]), br.PUSH_DURATION)
            pushed = True
        w.step()
        if not w.viable():
            break
        if pushed:
            ts.append(w.planner.duration)
    return min(ts), max(ts), w.viable()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench_out/lipm_tstar")
    args = ap.parse_args(argv)
    from bruce_common.params import load_node_params
    from bruce_experiments import bench_robustness as br
    from bruce_planner.config import NODE_NAME, PLANNER_PARAMS

    p0 = load_node_params(NODE_NAME, PLANNER_PARAMS)
    height = br.com_height()
    rows = []
    for i, w_eta in enumerate(W_ETAS):
        p = p0.replace(w_eta=w_eta)
        cells = []
        for d in DIRECTIONS:
            for ph in PHASES:
                for imp in IMPULSES:
                    lo, hi, ok = tstar_after_push(p, height, d, ph, imp)
                    cells.append({"direction_deg": d, "phase": ph, "impulse_Ns": imp, "t_star_min": round(lo, 4),
                                  "t_star_max": round(hi, 4), "survived": ok})
        alive = [c for c in cells if c["survived"]]
        row = {"w_eta": w_eta, "cells": cells, "survived": len(alive),
               "t_star_max": max(c["t_star_max"] for c in alive), "t_star_min": min(c["t_star_min"] for c in alive),
               "at_t_max": sum(c["t_star_max"] >= p.t_max - BOUND_TOL_S for c in alive),
               "at_t_min": sum(c["t_star_min"] <= p.t_min + BOUND_TOL_S for c in alive),
               "longer_by_10ms": sum(c["t_star_max"] >= p.t_nom + 0.01 for c in alive)}
        rows.append(row)
        print(f"[{i + 1}/{len(W_ETAS)}] w_eta {w_eta}: {row['survived']} of {len(cells)} pushes survived; T* "
              f"{row['t_star_min']:.3f}-{row['t_star_max']:.3f} s; at t_min in {row['at_t_min']}, at t_max in "
              f"{row['at_t_max']}, >= T_nom + 10 ms in {row['longer_by_10ms']}", file=sys.stderr, flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res = {"mode": "in-process LIPM walker", "com_height": height, "walk_speed": br.WALK_SPEED,
           "push_duration_s": br.PUSH_DURATION, "t_nom": p0.t_nom, "t_min": p0.t_min, "t_max": p0.t_max,
           "watch_s": WATCH_S, "rows": rows}
    (out / "lipm_tstar.json").write_text(json.dumps(res, indent=1))
    _plot(res, out / "lipm_tstar.png")
    d = rows[0]
    print(f"LIPM walker, w_eta {d['w_eta']} (Table I): T* after {d['survived']} survived pushes "
          f"{d['t_star_min']:.3f}-{d['t_star_max']:.3f} s (t_min {p0.t_min}, T_nom {p0.t_nom}, t_max {p0.t_max}); "
          f"at t_max in {d['at_t_max']}; lighter w_eta: "
          + ", ".join(f"{r['w_eta']}: max {r['t_star_max']:.3f} s" for r in rows[1:]))
    return 0


def _plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(res["rows"]), figsize=(4.0 * len(res["rows"]), 3.4), dpi=110, sharey=True)
    for ax, row in zip(axes, res["rows"]):
        alive = [c for c in row["cells"] if c["survived"]]
        for key, colour in (("t_star_min", "tab:blue"), ("t_star_max", "tab:red")):
            ax.scatter([c["impulse_Ns"] for c in alive], [c[key] for c in alive], s=8, c=colour, alpha=0.5,
                       label=key.replace("t_star_", "T* "))
        for y, label in ((res["t_min"], "t_min"), (res["t_nom"], "T_nom"), (res["t_max"], "t_max")):
            ax.axhline(y, color="k", lw=0.7, ls=":" if label == "T_nom" else "--")
            ax.text(0.2, y + 0.002, label, fontsize=7)
        ax.set_title(f"w_eta {row['w_eta']}", fontsize=9)
        ax.set_xlabel("push impulse [N s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("T* after the push [s]")
    axes[0].legend(fontsize=7, loc="center right")
    fig.suptitle("The LIPM walker's adapted step duration after a push (8 directions x 5 phases)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
