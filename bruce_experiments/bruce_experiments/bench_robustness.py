"""`bruce bench robustness`: how much the whole-body robot takes, in-process (sensor noise on),
beside what the LIPM with the same planner allows.

  pushes   the largest recoverable 0.1 s push impulse [N s] per direction and gait phase while
           walking at 0.3 m/s (bisection), and the LIPM bound for the same push
  slats    the highest random slats crossed at 0.3 m/s for 6 s (bisection)
  speeds   the fastest forward / backward / lateral speed and yaw rate held for 10 s (ladder)
  mass     the largest mass scale of the simulated robot walked at 0.3 m/s (ladder)
Writes DIR/robustness.json, DIR/robustness.md (the table) and DIR/robustness.png (the push grid as
heatmaps: the recoverable impulse, and its ratio to the LIPM bound).

Every cell is one task of bruce_experiments.sweep (local workers, default the cores, or a cluster by
address): a bisection is a chain of dependent walks, so each (direction, phase) bisection is one
task, the slats bisection another; each LIPM bound and each rung of a ladder is a task of its own (a
ladder's result is its highest rung with every lower rung walked, as when it was walked in order).
The results do not depend on the number of workers.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

PUSH_DURATION = 0.1
WALK_SPEED = 0.3
WALK_FROM_S = 1.0  # the push walks: stand until then, then walk at WALK_SPEED
PUSH_AFTER_S = 2.5  # the push comes at the first touchdown after this sim time, plus phase x T_nom
RECOVER_S = 2.5  # survive this long after the push
IMPULSE_HI = 8.0  # [N s] the push bisection's upper end
SLATS_HI = 0.03  # [m] the slats bisection's upper end
SLATS_ITERS, SLATS_ITERS_QUICK = 4, 3
SLATS_DURATION_S, SLATS_SEED = 6.0, 1
SPEED_DURATION_S = 11.0  # 1 s standing + 10 s held
MASS_DURATION_S = 6.0
LIPM_HI, LIPM_TOL = 20.0, 0.05  # [N s] the LIPM bisection's upper end and resolution
LIPM_STEPS_BEFORE_PUSH = 4  # undisturbed nominal steps (of exactly T_nom) before the LIPM push (right stance)
LIPM_FIRST_STEP = {"right": 0, "left": 1}  # the LIPM walker starts on its right foot: a left-stance push a step later
LIPM_AFTER_S = 3.0
LADDERS = {"forward": [(v, 0.0, 0.0) for v in (0.3, 0.4, 0.5)], "backward": [(-v, 0.0, 0.0) for v in (0.2, 0.3)],
           "lateral": [(0.0, v, 0.0) for v in (0.1, 0.15, 0.2)], "yaw": [(0.0, 0.0, w) for w in (0.5, 0.75, 1.0)]}
MASS_LADDER = (1.1, 1.2, 1.3)
PARTS = ("pushes", "slats", "speeds", "mass")
PHASES = (0.0, 0.2, 0.4, 0.6, 0.8)
HEATMAP_FILE = "robustness.png"
HEATMAP_SIZE_IN = (11.0, 4.8)
HEATMAP_DPI = 110
RATIO_CENTRE, RATIO_MIN_SPAN = 1.0, 0.05  # the ratio's colour scale: diverging around the LIPM bound
LUMA, DARK_LUMA = (0.299, 0.587, 0.114), 0.5  # white labels on dark cells


def _runner(**sim):
    from .inproc import InprocRunner

    return InprocRunner(sim_overrides={"sensor_noise": True, **sim})


def push_survived(direction_deg: float, phase: float, impulse, seed: int = 0, walk_from_s: float = WALK_FROM_S,
                  push_after_s: float = PUSH_AFTER_S, recover_s: float = RECOVER_S, info: dict | None = None,
                  make_runner=None) -> bool:
    """Walk at 0.3 m/s from walk_from_s; at the first touchdown after push_after_s plus phase x T_nom,
    push the torso with impulse / 0.1 s N for 0.1 s in the world direction; survive recover_s more.
    ``info`` (optional) gets the stance foot of the pushed step ("left" / "right"): the first swing foot is
    the one the DCM is farther from, so the sensor noise's seed decides it (seed 0: left). The robot is
    mirror-symmetric: one stance side over all directions covers every push, but a direction pushes a
    different way on the other side (90 deg, left: towards the stance foot in left stance). ``make_runner``
    (optional): builds the in-process runner from the sim's overrides (other nodes' parameters). ``impulse`` may be a
    function of the pushed step's stance ("left" / "right") instead of a number: a push scaled to the LIPM bound of
    that stance (the seed decides the stance)."""
    r = (make_runner or _runner)(seed=seed)
    r.run_until(walk_from_s)
    r.set_command(WALK_SPEED, 0.0, 0.0)
    r.start_walking()
    r.run_until(push_after_s)
    n0 = r.planner.step_count
    while r.planner.step_count == n0 and not r.log.fell:
        r.tick()
    from bruce_planner.core import LEFT

    stance = "left" if r.planner.stance == LEFT else "right"
    if info is not None:
        info["stance"] = stance
    if callable(impulse):
        impulse = impulse(stance)
        if info is not None:
            info["impulse_Ns"] = impulse
    t_push = r.sim.time + phase * r.planner.p.t_nom
    f = impulse / PUSH_DURATION
    a = math.radians(direction_deg)
    r.schedule_push(t_push, (f * math.cos(a), f * math.sin(a), 0.0), PUSH_DURATION)
    log = r.run_until(t_push + recover_s)
    return not log.fell


def bisect(fn, lo: float, hi: float, iters: int) -> float:
    """The largest x in [lo, hi] with fn(x) (fn(lo) assumed true: no push, flat ground)."""
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if fn(mid):
            lo = mid
        else:
            hi = mid
    return lo


def push_cell(direction_deg: float, phase: float, iters: int, hi: float = IMPULSE_HI, seed: int = 0,
              walk_from_s: float = WALK_FROM_S, push_after_s: float = PUSH_AFTER_S,
              recover_s: float = RECOVER_S) -> dict:
    """One push-grid cell (a sweep task): the bisection of the recoverable impulse, a chain of walks, and the stance
    foot of the pushed step (the seed decides it, not the push: every walk of the chain reports the same one)."""
    stances = set()

    def survived(x: float) -> bool:
        info = {}
        ok = push_survived(direction_deg, phase, x, seed, walk_from_s, push_after_s, recover_s, info=info)
        stances.add(info["stance"])
        return ok

    got = bisect(survived, 0.0, hi, iters)
    stance = stances.pop() if len(stances) == 1 else None  # None: the walks disagreed (no LIPM bound to compare)
    return {"direction_deg": direction_deg, "phase": phase, "impulse_Ns": got, "stance": stance}


def com_height() -> float:
    from bruce_common.params import load_node_params
    from bruce_wbc.config import NODE_NAME as WBC
    from bruce_wbc.config import WBC_PARAMS

    return load_node_params(WBC, WBC_PARAMS).stand_com_height


def lipm_bound(direction_deg: float, phase: float, com_height: float, tol: float = LIPM_TOL,
               stance: str = "right") -> float:
    """The LIPM walker's largest recoverable push in a step on the ``stance`` foot ("left" / "right"). The robot's
    bound must be the one of its own pushed step's stance: a world direction pushes towards the stance foot on one
    side and away from it on the other (90 deg late in a step: 1.29 N s in right stance, 1.68 in left)."""
    from bruce_common.params import load_node_params
    from bruce_planner.config import NODE_NAME, PLANNER_PARAMS
    from bruce_planner.lipm import max_recoverable_impulse

    if stance not in LIPM_FIRST_STEP:
        raise ValueError(f"stance must be 'left' or 'right', not {stance!r}")
    p = load_node_params(NODE_NAME, PLANNER_PARAMS)
    a = math.radians(direction_deg)
    # the walker starts on its right foot and its nominal steps last exactly T_nom: a left-stance push one step later
    steps = LIPM_STEPS_BEFORE_PUSH + LIPM_FIRST_STEP[stance]
    t_push = steps * p.t_nom + phase * p.t_nom
    # the robot's push: the same impulse as a constant force over PUSH_DURATION (an instantaneous impulse is a
    # harder push for the LIPM at the start of a step and an easier one late in it, where a 0.1 s push runs past
    # the planner's adaptation cutoff into the next step: the bound compared with the robot's must be the same push)
    return max_recoverable_impulse(p, com_height, (math.cos(a), math.sin(a)), lo=0.0, hi=LIPM_HI, tol=tol,
                                   t_push=t_push, duration=t_push + LIPM_AFTER_S, cmd=(WALK_SPEED, 0.0, 0.0),
                                   push_duration=PUSH_DURATION)


def lipm_cell(direction_deg: float, phase: float, com_height: float, tol: float = LIPM_TOL,
              stance: str = "right") -> dict:
    """One LIPM bound (a sweep task)."""
    return {"direction_deg": direction_deg, "phase": phase, "stance": stance,
            "lipm_bound_Ns": lipm_bound(direction_deg, phase, com_height, tol, stance)}


def walks(duration: float, cmd, **sim) -> bool:
    from .scenario import Scenario, metrics, run_inproc

    sc = Scenario(duration=duration, commands=[(0.0, *cmd)], sensor_noise=True, **sim)
    return not metrics(sc, run_inproc(sc))["fell"]


def walk_cell(duration: float, cmd, **sim) -> dict:
    """One rung of a ladder (a sweep task)."""
    return {"walked": walks(duration, tuple(cmd), **sim)}


def slats_cell(iters: int, hi: float = SLATS_HI, duration: float = SLATS_DURATION_S, seed: int = SLATS_SEED) -> dict:
    """The slats bisection (a sweep task: a chain of walks)."""
    h = bisect(lambda x: walks(duration, (WALK_SPEED, 0.0, 0.0), terrain="slats", terrain_height=x, seed=seed),
               0.0, hi, iters)
    return {"slats_max_height_m": h}


def directions_deg(directions: int) -> list[float]:
    return [360.0 * k / directions for k in range(directions)]


def lipm_table(directions: int = 8, phases=PHASES, height: float | None = None, workers: int | None = None,
               address: str | None = None, tol: float = LIPM_TOL, stance: str = "right") -> list[dict]:
    """The LIPM bound per direction and phase in a ``stance`` step, one sweep task each."""
    from . import sweep

    h = com_height() if height is None else height
    cells = [{"direction_deg": d, "phase": float(ph), "com_height": h, "tol": tol, "stance": stance}
             for d in directions_deg(directions) for ph in phases]
    results = sweep.run(lipm_cell, cells, workers=workers, address=address, setup=(), label="LIPM bounds")
    return [r.value if r.ok else {**r.params, "lipm_bound_Ns": None, "error": r.error} for r in results]


def _ladder_best(rungs, walked) -> float:
    """The highest rung with every lower rung walked (0 if the first did not); None (a failed task)
    stops the ladder like a fall."""
    best = 0.0
    for rung, ok in zip(rungs, walked):
        if not ok:
            break
        best = rung
    return best


def run(out_dir: Path, directions: int = 8, phases=PHASES, iters: int = 5, hi: float = IMPULSE_HI,
        quick: bool = False, workers: int | None = None, address: str | None = None, parts=PARTS, seed: int = 0,
        walk_from_s: float = WALK_FROM_S, push_after_s: float = PUSH_AFTER_S, recover_s: float = RECOVER_S,
        lipm_tol: float = LIPM_TOL, progress: bool = True) -> dict:
    from . import sweep

    unknown = set(parts) - set(PARTS)
    if unknown:
        raise ValueError(f"unknown parts {sorted(unknown)} (of {PARTS})")
    out_dir.mkdir(parents=True, exist_ok=True)
    height = com_height()
    t0 = time.monotonic()
    res = {"walk_speed": WALK_SPEED, "push_duration_s": PUSH_DURATION, "bisection_iters": iters,
           "resolution_Ns": hi / 2 ** iters, "lipm_resolution_Ns": lipm_tol, "lipm_push_duration_s": PUSH_DURATION,
           "pushes": []}

    def say(msg):
        print(f"[{time.monotonic() - t0:6.0f} s] {msg}", flush=True)

    # the tasks, the longest first (they start in this order; the results do not depend on it)
    tasks = []
    slats_iters = SLATS_ITERS_QUICK if quick else SLATS_ITERS
    if "slats" in parts:
        tasks.append(sweep.Task(slats_cell, {"iters": slats_iters}, "slats"))
    grid = [(d, float(ph)) for d in directions_deg(directions) for ph in phases] if "pushes" in parts else []
    tasks += [sweep.Task(push_cell, {"direction_deg": d, "phase": ph, "iters": iters, "hi": hi, "seed": seed,
                                     "walk_from_s": walk_from_s, "push_after_s": push_after_s,
                                     "recover_s": recover_s}, "push") for d, ph in grid]
    if "speeds" in parts:
        tasks += [sweep.Task(walk_cell, {"duration": SPEED_DURATION_S, "cmd": list(c)}, f"speed {name}")
                  for name, cmds in LADDERS.items() for c in cmds]
    if "mass" in parts:
        tasks += [sweep.Task(walk_cell, {"duration": MASS_DURATION_S, "cmd": [WALK_SPEED, 0.0, 0.0], "mass_scale": k},
                             "mass") for k in MASS_LADDER]

    with sweep.Engine(workers, address, setup=(sweep.WARM_UP,), progress=progress) as eng:
        say(f"{len(tasks)} tasks on {eng.n_workers} worker(s) ({'cluster ' + address if address else 'local'}), "
            f"then {len(grid)} LIPM bounds; engine up in {eng.startup_s:.1f} s")
        results = eng.run(tasks, label="bench robustness")
        # the LIPM bound of each push cell in the stance of the robot's pushed step, which its walks report
        pushed = {(r.params["direction_deg"], r.params["phase"]): (r.value["stance"] if r.ok else None)
                  for r in results if r.label == "push"}
        lipm = [sweep.Task(lipm_cell, {"direction_deg": d, "phase": ph, "com_height": height, "tol": lipm_tol,
                                       "stance": st}, "lipm") for (d, ph), st in pushed.items() if st is not None]
        results += eng.run(lipm, label="LIPM bounds") if lipm else []
        res |= {"engine": sweep.ENGINE, "workers": eng.n_workers, "address": address,
                "engine_startup_s": round(eng.startup_s, 2)}
    by = {}
    for r in results:
        by.setdefault(r.label, []).append(r)
    bounds = {(r.params["direction_deg"], r.params["phase"]): (r.value["lipm_bound_Ns"] if r.ok else None)
              for r in by.get("lipm", [])}
    for r in by.get("push", []):
        d, ph = r.params["direction_deg"], r.params["phase"]
        got, bound = (r.value["impulse_Ns"] if r.ok else None), bounds.get((d, ph))
        ratio = got / bound if (got is not None and bound) else None
        stance = r.value["stance"] if r.ok else None
        res["pushes"].append({"direction_deg": d, "phase": ph, "impulse_Ns": got, "stance": stance,
                              "lipm_bound_Ns": bound, "ratio": ratio})
        say(f"push {d:5.1f} deg at phase {ph:.1f} ({stance} stance): {_fmt(got)} N s (LIPM {_fmt(bound)} N s)")
    if "slats" in parts:
        r = by["slats"][0]
        res["slats_max_height_m"] = r.value["slats_max_height_m"] if r.ok else None
        say(f"slats: {_fmt(None if not r.ok else r.value['slats_max_height_m'] * 100, '.1f')} cm")
    if "speeds" in parts:
        res["speeds"] = {}
        for name, cmds in LADDERS.items():
            rs = by[f"speed {name}"]
            res["speeds"][name] = _ladder_best([max(abs(x) for x in c) for c in cmds],
                                               [r.ok and r.value["walked"] for r in rs])
            say(f"speed {name}: {res['speeds'][name]}")
    if "mass" in parts:
        res["mass_scale_max"] = _ladder_best(MASS_LADDER, [r.ok and r.value["walked"] for r in by["mass"]]) or 1.0
        say(f"mass scale: {res['mass_scale_max']}")
    res["failures"] = sweep.failures(results)
    res["cells_wall_s"] = round(sum(r.wall_s for r in results), 1)
    res["cells_cpu_s"] = round(sum(r.cpu_s for r in results), 1)
    res["wall_s"] = round(time.monotonic() - t0, 1)
    (out_dir / "robustness.json").write_text(json.dumps(res, indent=2))
    (out_dir / "robustness.md").write_text(table(res))
    if res["pushes"]:
        heatmap(res, out_dir / HEATMAP_FILE)
    print(table(res))
    return res


def _fmt(v, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def _grid(res: dict):
    phases = sorted({p["phase"] for p in res["pushes"]})
    dirs = sorted({p["direction_deg"] for p in res["pushes"]})
    return dirs, phases, {(p["direction_deg"], p["phase"]): p for p in res["pushes"]}


def table(res: dict) -> str:
    dirs, phases, cell = _grid(res)
    lines = []
    if dirs:
        lines += ["| direction | " + " | ".join(f"phase {ph:.1f}" for ph in phases) + " |",
                  "|---|" + "---|" * len(phases)]
        for d in dirs:
            row = [f"{_fmt(cell[(d, ph)]['impulse_Ns'])} ({_fmt(cell[(d, ph)]['lipm_bound_Ns'])})" for ph in phases]
            lines.append(f"| {d:.0f} deg | " + " | ".join(row) + " |")
        lines.append("")
        stances = sorted({str(p.get("stance")) for p in res["pushes"]})
        lines.append("Largest recoverable 0.1 s push impulse [N s] walking at 0.3 m/s (the LIPM bound with the same "
                     f"planner in the same stance in brackets; the pushed step's stance: {', '.join(stances)}); "
                     "0 deg = forward, 90 deg = left.")
    got = [p["impulse_Ns"] for p in res["pushes"] if p["impulse_Ns"] is not None]
    worst = min(got) if got else math.nan
    slats = res.get("slats_max_height_m")
    lines.append(f"Worst phase and direction: {worst:.2f} N s. Slats crossed: "
                 f"{_fmt(None if slats is None else slats * 100, '.1f')} cm. Speeds held 10 s: {res.get('speeds')}. "
                 f"Mass scale walked: {res.get('mass_scale_max')}.")
    if res.get("workers"):
        lines.append(f"{res['wall_s']} s wall on {res['workers']} worker(s) (cells: {res.get('cells_wall_s')} s wall, "
                     f"{res.get('cells_cpu_s')} s CPU).")
    for f in res.get("failures", []):
        lines.append(f"- FAILED {f['label']} {f['params']}: {f['error']}")
    return "\n".join(lines) + "\n"


def heatmap(res: dict, path: Path) -> Path:
    """The push grid, direction x phase: the recoverable impulse [N s] and its ratio to the LIPM bound
    (a failed cell is blank)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    dirs, phases, cell = _grid(res)

    def grid(key):
        return np.array([[np.nan if cell[(d, ph)][key] is None else cell[(d, ph)][key] for ph in phases]
                         for d in dirs], dtype=float)

    from matplotlib.colors import TwoSlopeNorm

    ratio = grid("ratio")
    finite = ratio[np.isfinite(ratio)]
    lo = min(finite.min(), RATIO_CENTRE - RATIO_MIN_SPAN) if finite.size else RATIO_CENTRE - RATIO_MIN_SPAN
    hi = max(finite.max(), RATIO_CENTRE + RATIO_MIN_SPAN) if finite.size else RATIO_CENTRE + RATIO_MIN_SPAN
    panels = ((grid("impulse_Ns"), "recoverable impulse [N s]", "viridis", None),
              (ratio, "ratio to the LIPM bound (1 = the bound)", "RdBu", TwoSlopeNorm(RATIO_CENTRE, lo, hi)))
    fig, axes = plt.subplots(1, 2, figsize=HEATMAP_SIZE_IN)
    for ax, (z, title, cmap, norm) in zip(axes, panels):
        im = ax.imshow(z, origin="lower", aspect="auto", cmap=cmap, norm=norm)
        for i in range(len(dirs)):
            for j in range(len(phases)):
                if np.isfinite(z[i, j]):
                    r, g, b, _a = im.cmap(im.norm(z[i, j]))
                    dark = LUMA[0] * r + LUMA[1] * g + LUMA[2] * b < DARK_LUMA
                    ax.text(j, i, f"{z[i, j]:.2f}", ha="center", va="center", fontsize=8,
                            color="white" if dark else "black")
        ax.set_xticks(range(len(phases)), [f"{ph:.1f}" for ph in phases])
        ax.set_yticks(range(len(dirs)), [f"{d:.0f}" for d in dirs])
        ax.set_xlabel("gait phase at the push [fraction of T_nom]")
        ax.set_ylabel("push direction [deg] (0 forward, 90 left)")
        ax.set_title(title)
        fig.colorbar(im, ax=ax)
    fig.suptitle(f"Push recovery walking at {res['walk_speed']} m/s, {res['push_duration_s']} s pushes "
                 f"(bisection resolution {res['resolution_Ns']:.2f} N s)")
    fig.tight_layout()
    fig.savefig(path, dpi=HEATMAP_DPI)
    plt.close(fig)
    return path
