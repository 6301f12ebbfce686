#!/usr/bin/env python3
"""Push survival over sensor-noise seeds, configurations side by side (in-process, noise on).

`bruce bench robustness` bisects each push cell on one seed, and a cell flips with a 0.25 N s step: a change
that wins or loses a few cells there may be the seed. This pushes fixed cells (direction, phase, impulse) on
many seeds with each configuration and counts the walks that did not fall, as the bench's push walk does
(bench_robustness.push_survived: 0.3 m/s, a 0.1 s push at the phase of the step after 2.5 s, 2.5 s to recover).

    python scripts/push_seeds.py --out DIR [--seeds 1-14] [--workers 2] \
        [--config NAME='{"planner": {...}, "wbc": {...}}' ...]

Without --config: the defaults alone. The default cells are the defaults' seed-0 limits at the bench's hard
cells (session 11). The seed also decides the stance foot of the pushed step (seed 0, the bench's: left), and a
direction pushes a different way on the other side (90 deg in left stance: towards the stance foot): the
results are also given per stance side. Writes DIR/push_seeds.json and DIR/push_seeds.png; prints one line per
configuration.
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


def _walk(task) -> tuple:
    name, cfg, (direction, phase, impulse), seed = task
    from bruce_experiments import bench_robustness as br
    from bruce_experiments.inproc import InprocRunner

    def runner(**sim):
        return InprocRunner(sim_overrides={"sensor_noise": True, **sim}, planner_overrides=cfg.get("planner", {}),
                            wbc_overrides=cfg.get("wbc", {}))

    info = {}  # the bench's push walk, with this configuration's nodes
    ok = bool(br.push_survived(direction, phase, impulse, seed=seed, info=info, make_runner=runner))
    return name, (direction, phase, impulse), seed, ok, info["stance"]


def _plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(result["configs"])
    labels = [f"{d:g} deg\n{ph:g}\n{imp:g} N s" for d, ph, imp in result["cells"]]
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
    ax.set_title(f"push survival over seeds {result['seeds'][0]}-{result['seeds'][-1]} (in-process, noise on; "
                 "direction, phase of the step, impulse)", fontsize=9)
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
    a = ap.parse_args(argv)
    configs = {"defaults": {}} if not a.config else {}
    for c in a.config:
        name, _, text = c.partition("=")
        configs[name] = json.loads(text)
    seeds = _seeds(a.seeds)
    tasks = [(n, cfg, cell, s) for n, cfg in configs.items() for cell in CELLS for s in seeds]
    a.out.mkdir(parents=True, exist_ok=True)
    t0, done, survived, stances = time.monotonic(), 0, {}, {}
    with ProcessPoolExecutor(max_workers=a.workers) as pool:
        for name, cell, seed, ok, stance in pool.map(_walk, tasks):
            survived[(name, cell, seed)] = ok
            stances[(name, seed)] = stance
            done += 1
            if done % 20 == 0 or done == len(tasks):
                print(f"  {done} of {len(tasks)} walks, {time.monotonic() - t0:.0f} s", flush=True)
    result = {"seeds": seeds, "cells": [list(c) for c in CELLS], "wall_s": round(time.monotonic() - t0, 1),
              "configs": {}}
    for name, cfg in configs.items():
        cells = [{"direction_deg": d, "phase": ph, "impulse_Ns": imp, "seeds": len(seeds),
                  "survived": sum(survived[(name, (d, ph, imp), s)] for s in seeds),
                  "fell_seeds": [s for s in seeds if not survived[(name, (d, ph, imp), s)]]} for d, ph, imp in CELLS]
        side = {s: stances[(name, s)] for s in seeds}
        by_side = {st: {"seeds": [s for s in seeds if side[s] == st],
                        "survived": sum(survived[(name, c, s)] for c in CELLS for s in seeds if side[s] == st),
                        "walks": len(CELLS) * sum(side[s] == st for s in seeds)} for st in ("left", "right")}
        result["configs"][name] = {"overrides": cfg, "cells": cells, "walks": len(CELLS) * len(seeds),
                                   "survived": sum(c["survived"] for c in cells), "by_stance": by_side}
    (a.out / "push_seeds.json").write_text(json.dumps(result, indent=1))
    _plot(result, a.out / "push_seeds.png")
    for name, r in result["configs"].items():
        sides = ", ".join(f"{st} stance {v['survived']} of {v['walks']}" for st, v in r["by_stance"].items())
        print(f"push seeds: {name}: {r['survived']} of {r['walks']} walks survived "
              f"({100.0 * r['survived'] / r['walks']:.0f} %; {sides}; {len(CELLS)} cells x seeds {a.seeds}; "
              "in-process)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
