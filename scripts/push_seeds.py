#!/usr/bin/env python3
"""Push survival over sensor-noise seeds, configurations side by side (in-process, noise on).

`bruce bench robustness` bisects each push cell on one seed, and a cell flips with a 0.25 N s step: a change
that wins or loses a few cells there may be the seed. This pushes fixed cells (direction, phase, impulse) on
many seeds with each configuration and counts the walks that did not fall, as the bench's push walk does
(bench_robustness.push_survived: 0.3 m/s, a 0.1 s push at the phase of the step after 2.5 s, 2.5 s to recover).

    python scripts/push_seeds.py --out DIR [--seeds 1-14] [--workers 2] \
        [--config NAME='{"planner": {...}, "wbc": {...}}' ...]

Without --config: the defaults alone. The default cells are the defaults' seed-0 limits at the bench's hard
cells (session 11). With --lipm-fraction F the cells are the bench's whole grid (8 directions x 5 phases), each
pushed with F times the LIPM walker's bound in the stance of the walk's pushed step (the issue's robustness target
is the share of cells at >= 80 % of that bound, which the bench measures on one seed). The seed also decides the
stance foot of the pushed step (seed 0, the bench's: left), and a direction pushes a different way on the other
side (90 deg in left stance: towards the stance foot): the results are also given per stance side. Writes
DIR/push_seeds.json and DIR/push_seeds.png; prints one line per configuration.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # nothing here uses DDS; the rule holds anyway

CELLS = ((90, 0.0, 1.75), (90, 0.2, 2.25), (45, 0.0, 2.5), (45, 0.2, 3.0), (135, 0.0, 2.5), (180, 0.4, 5.25),
         (225, 0.6, 2.75), (270, 0.6, 2.0), (270, 0.8, 1.5), (0, 0.6, 3.5), (90, 0.8, 1.5), (315, 0.6, 3.0))
PLOT_SIZE_IN, PLOT_DPI = (11.0, 4.2), 110


def _seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def _lipm_bounds(fraction: float, workers: int) -> dict:
    """(direction, phase, stance) -> fraction x the LIPM walker's bound, for the bench's grid and both stances."""
    from bruce_experiments import bench_robustness as br

    out = {}
    for st in ("left", "right"):
        for c in br.lipm_table(workers=workers, stance=st):
            if c["lipm_bound_Ns"] is None:
                raise RuntimeError(f"LIPM bound failed: {c}")
            out[(c["direction_deg"], c["phase"], st)] = fraction * c["lipm_bound_Ns"]
    return out


def _walk(task) -> tuple:
    name, cfg, (direction, phase, impulse), seed = task
    if isinstance(impulse, dict):  # by stance: {"left": N s, "right": N s}
        by_stance = impulse
        impulse = lambda stance: by_stance[stance]  # noqa: E731
    from bruce_experiments import bench_robustness as br
    from bruce_experiments.inproc import InprocRunner

    def runner(**sim):
        return InprocRunner(sim_overrides={"sensor_noise": True, **sim}, planner_overrides=cfg.get("planner", {}),
                            wbc_overrides=cfg.get("wbc", {}))

    info = {}  # the bench's push walk, with this configuration's nodes
    ok = bool(br.push_survived(direction, phase, impulse, seed=seed, info=info, make_runner=runner))
    return name, (direction, phase), seed, ok, info["stance"]


def _plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(result["configs"])
    fraction = result.get("lipm_fraction")
    labels = [f"{d:g} deg\n{ph:g}" + ("" if isinstance(imp, dict) else f"\n{imp:g} N s")
              for d, ph, imp in result["cells"]]
    x = np.arange(len(labels))
    width = 0.8 / len(names)
    fig, ax = plt.subplots(figsize=PLOT_SIZE_IN)
    for i, name in enumerate(names):
        frac = [c["survived"] / c["seeds"] for c in result["configs"][name]["cells"]]
        total = result["configs"][name]
        ax.bar(x + (i - (len(names) - 1) / 2) * width, frac, width,
               label=f"{name}: {total['survived']} of {total['walks']}")
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("survived (share of seeds)")
    what = f"{fraction:g} x the LIPM bound of the stance" if fraction is not None else "impulse"
    ax.set_title(f"push survival over seeds {result['seeds'][0]}-{result['seeds'][-1]} (in-process, noise on; "
                 f"direction, phase of the step, {what})", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=PLOT_DPI)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seeds", default="1-14", help="sensor-noise seeds: 1-14 or 1,3,5")
    ap.add_argument("--workers", type=int, default=len(os.sched_getaffinity(0)))
    ap.add_argument("--config", action="append", default=[], metavar="NAME=JSON",
                    help='a configuration: NAME={"planner": {...}, "wbc": {...}} (parameter overrides)')
    ap.add_argument("--lipm-fraction", type=float, default=None, metavar="F",
                    help="push the bench's 40 cells with F x the LIPM bound of the pushed step's stance")
    a = ap.parse_args(argv)
    cells = CELLS
    if a.lipm_fraction is not None:
        from bruce_experiments import bench_robustness as br

        t = time.monotonic()
        lipm = _lipm_bounds(a.lipm_fraction, a.workers)
        cells = tuple((d, float(ph), {st: round(lipm[(d, float(ph), st)], 4) for st in ("left", "right")})
                      for d in br.directions_deg(8) for ph in br.PHASES)
        print(f"  LIPM bounds of 40 cells x 2 stances in {time.monotonic() - t:.0f} s", flush=True)
    configs = {"defaults": {}} if not a.config else {}
    for c in a.config:
        name, _, text = c.partition("=")
        configs[name] = json.loads(text)
    seeds = _seeds(a.seeds)
    tasks = [(n, cfg, cell, s) for n, cfg in configs.items() for cell in cells for s in seeds]
    a.out.mkdir(parents=True, exist_ok=True)
    t0, done, survived, stances = time.monotonic(), 0, {}, {}
    with ProcessPoolExecutor(max_workers=a.workers) as pool:
        for name, cell, seed, ok, stance in pool.map(_walk, tasks):
            survived[(name, cell, seed)] = ok
            stances[(name, seed)] = stance
            done += 1
            if done % 20 == 0 or done == len(tasks):
                print(f"  {done} of {len(tasks)} walks, {time.monotonic() - t0:.0f} s", flush=True)
    result = {"seeds": seeds, "cells": [list(c) for c in cells], "lipm_fraction": a.lipm_fraction,
              "wall_s": round(time.monotonic() - t0, 1), "configs": {}}
    for name, cfg in configs.items():
        rows = [{"direction_deg": d, "phase": ph, "impulse_Ns": imp, "seeds": len(seeds),
                 "survived": sum(survived[(name, (d, ph), s)] for s in seeds),
                 "fell_seeds": [s for s in seeds if not survived[(name, (d, ph), s)]]} for d, ph, imp in cells]
        side = {s: stances[(name, s)] for s in seeds}
        by_side = {st: {"seeds": [s for s in seeds if side[s] == st],
                        "survived": sum(survived[(name, c[:2], s)] for c in cells for s in seeds if side[s] == st),
                        "walks": len(cells) * sum(side[s] == st for s in seeds)} for st in ("left", "right")}
        result["configs"][name] = {"overrides": cfg, "cells": rows, "walks": len(cells) * len(seeds),
                                   "survived": sum(c["survived"] for c in rows), "by_stance": by_side,
                                   "cells_all_seeds": sum(c["survived"] == len(seeds) for c in rows),
                                   "cells_most_seeds": sum(2 * c["survived"] > len(seeds) for c in rows)}
    (a.out / "push_seeds.json").write_text(json.dumps(result, indent=1))
    _plot(result, a.out / "push_seeds.png")
    for name, r in result["configs"].items():
        sides = ", ".join(f"{st} stance {v['survived']} of {v['walks']}" for st, v in r["by_stance"].items())
        print(f"push seeds: {name}: {r['survived']} of {r['walks']} walks survived "
              f"({100.0 * r['survived'] / r['walks']:.0f} %; {sides}; {len(cells)} cells x seeds {a.seeds}; "
              f"cells survived on every seed {r['cells_all_seeds']}, on most {r['cells_most_seeds']}; in-process)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
