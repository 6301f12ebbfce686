#!/usr/bin/env python3
"""What the LIPM walker allows for a lateral push late in a step, against the planner's reachability and
step-time bounds (in-process, the ideal LIPM under the same planner, no robot).

`bruce bench robustness` compares every push cell of the robot with the LIPM walker's bound for the same
0.1 s push. Late in a step (phase 0.6-0.8 of T_nom) the step cannot adapt any more (the paper's 0.05 s cutoff),
and the next step is limited by the outer lateral reach (`step_width_max`) and the shortest step (`t_min`): the
bound there is what any controller under this planner can take. This script measures that bound for the
sideways pushes (90 and 270 deg) over a grid of step_width_max and t_min.

  python scripts/lipm_reach.py [--out bench_out/lipm_reach]  -> DIR/lipm_reach.json, DIR/lipm_reach.png
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

WIDTHS = (0.25, 0.30, 0.35, 0.40)  # [m] step_width_max (the reference: BRUCE's outer lateral reach 0.20-0.25)
T_MINS = (0.18, 0.15)  # [s] t_min (params/planner.yaml: 0.18)
DIRECTIONS = (90.0, 270.0)
PHASES = (0.6, 0.8)
TARGET_NS = 2.0  # issue 16: the worst cell of the push grid


def bound(p, height: float, direction_deg: float, phase: float) -> float:
    from bruce_experiments import bench_robustness as br
    from bruce_planner.lipm import max_recoverable_impulse

    a = math.radians(direction_deg)
    t_push = br.LIPM_STEPS_BEFORE_PUSH * p.t_nom + phase * p.t_nom  # as bench_robustness.lipm_bound
    return max_recoverable_impulse(p, height, (math.cos(a), math.sin(a)), lo=0.0, hi=br.LIPM_HI, tol=br.LIPM_TOL,
                                   t_push=t_push, duration=t_push + br.LIPM_AFTER_S, cmd=(br.WALK_SPEED, 0.0, 0.0),
                                   push_duration=br.PUSH_DURATION)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench_out/lipm_reach")
    args = ap.parse_args(argv)
    from bruce_common.params import load_node_params
    from bruce_experiments import bench_robustness as br
    from bruce_planner.config import NODE_NAME, PLANNER_PARAMS

    p0 = load_node_params(NODE_NAME, PLANNER_PARAMS)
    height = br.com_height()
    rows = []
    n = len(WIDTHS) * len(T_MINS)
    for i, (w, tmin) in enumerate((w, t) for w in WIDTHS for t in T_MINS):
        p = p0.replace(step_width_max=w, t_min=tmin)
        cells = {f"{d:.0f}/{ph}": bound(p, height, d, ph) for d in DIRECTIONS for ph in PHASES}
        rows.append({"step_width_max": w, "t_min": tmin, "bounds_Ns": cells, "worst_Ns": min(cells.values())})
        print(f"[{i + 1}/{n}] step_width_max {w:.2f} t_min {tmin:.2f}: worst {rows[-1]['worst_Ns']:.2f} N s "
              + " ".join(f"{k} {v:.2f}" for k, v in cells.items()), file=sys.stderr, flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res = {"mode": "in-process LIPM walker", "push_duration_s": br.PUSH_DURATION, "walk_speed": br.WALK_SPEED,
           "com_height": height, "adapt_cutoff": p0.adapt_cutoff, "defaults": {
               "step_width_max": p0.step_width_max, "t_min": p0.t_min}, "rows": rows}
    (out / "lipm_reach.json").write_text(json.dumps(res, indent=1))
    _plot(rows, out / "lipm_reach.png")
    at = next(r for r in rows if r["step_width_max"] == p0.step_width_max and r["t_min"] == p0.t_min)
    need = [r for r in rows if r["worst_Ns"] >= TARGET_NS]
    first = min(need, key=lambda r: (r["step_width_max"], -r["t_min"])) if need else None
    print(f"LIPM worst sideways late-step bound at the defaults (step_width_max {at['step_width_max']}, t_min "
          f"{at['t_min']}): {at['worst_Ns']:.2f} N s; >= {TARGET_NS} N s first at "
          + (f"step_width_max {first['step_width_max']}, t_min {first['t_min']}" if first else "none of the grid"))
    return 0


def _plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 3.6), dpi=110)
    for tmin in T_MINS:
        rs = [r for r in rows if r["t_min"] == tmin]
        ax.plot([r["step_width_max"] for r in rs], [r["worst_Ns"] for r in rs], "o-", label=f"t_min {tmin} s")
    ax.axhline(TARGET_NS, color="k", ls="--", lw=0.8, label="issue 16 target")
    ax.set_xlabel("step_width_max [m]")
    ax.set_ylabel("worst LIPM bound [N s]")
    ax.set_title("Sideways 0.1 s push late in a step (phases 0.6, 0.8)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
