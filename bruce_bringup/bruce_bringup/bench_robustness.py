"""`bruce bench robustness`: how much the whole-body robot takes, in-process (sensor noise on),
beside what the LIPM with the same planner allows.

  pushes   the largest recoverable 0.1 s push impulse [N s] per direction and gait phase while
           walking at 0.3 m/s (bisection), and the LIPM bound for the same push
  slats    the highest random slats crossed at 0.3 m/s for 6 s (bisection)
  speeds   the fastest forward / backward / lateral speed and yaw rate held for 10 s (ladder)
  mass     the largest mass scale of the simulated robot walked at 0.3 m/s (ladder)
Writes DIR/robustness.json and DIR/robustness.md (the table).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

PUSH_DURATION = 0.1
WALK_SPEED = 0.3


def _runner(**sim):
    from .inproc import InprocRunner

    return InprocRunner(sim_overrides={"sensor_noise": True, **sim})


def push_survived(direction_deg: float, phase: float, impulse: float, seed: int = 0) -> bool:
    """Walk at 0.3 m/s; at the first touchdown after 2.5 s plus phase x T_nom, push the torso
    with impulse / 0.1 s N for 0.1 s in the world direction; survive 2.5 s more."""
    r = _runner(seed=seed)
    r.run_until(1.0)
    r.set_command(WALK_SPEED, 0.0, 0.0)
    r.start_walking()
    r.run_until(2.5)
    n0 = r.planner.step_count
    while r.planner.step_count == n0 and not r.log.fell:
        r.tick()
    t_push = r.sim.time + phase * r.planner.p["t_nom"]
    f = impulse / PUSH_DURATION
    a = math.radians(direction_deg)
    r.schedule_push(t_push, (f * math.cos(a), f * math.sin(a), 0.0), PUSH_DURATION)
    log = r.run_until(t_push + 2.5)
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


def lipm_bound(direction_deg: float, phase: float, com_height: float) -> float:
    from bruce_description.params import load_node_params
    from bruce_planner.config import NODE_NAME, PLANNER_PARAMS
    from bruce_planner.lipm import max_recoverable_impulse

    p = load_node_params(NODE_NAME, PLANNER_PARAMS)
    a = math.radians(direction_deg)
    t_push = 4 * p["t_nom"] + phase * p["t_nom"]  # undisturbed nominal steps last exactly T_nom
    return max_recoverable_impulse(p, com_height, (math.cos(a), math.sin(a)), lo=0.0, hi=20.0, tol=0.05,
                                   t_push=t_push, duration=t_push + 3.0, cmd=(WALK_SPEED, 0.0, 0.0))


def walks(duration: float, cmd, **sim) -> bool:
    from .scenario import Scenario, metrics, run_inproc

    sc = Scenario(duration=duration, commands=[(0.0, *cmd)], sensor_noise=True, **sim)
    return not metrics(sc, run_inproc(sc))["fell"]


def run(out_dir: Path, directions: int = 8, phases=(0.0, 0.2, 0.4, 0.6, 0.8), iters: int = 5, hi: float = 8.0,
        quick: bool = False) -> dict:
    from bruce_description.params import load_node_params
    from bruce_wbc.config import NODE_NAME as WBC
    from bruce_wbc.config import WBC_PARAMS

    out_dir.mkdir(parents=True, exist_ok=True)
    com_height = load_node_params(WBC, WBC_PARAMS)["stand_com_height"]
    t0 = time.monotonic()
    res = {"walk_speed": WALK_SPEED, "push_duration_s": PUSH_DURATION, "bisection_iters": iters,
           "resolution_Ns": hi / 2 ** iters, "pushes": []}

    def say(msg):
        print(f"[{time.monotonic() - t0:6.0f} s] {msg}", flush=True)

    for k in range(directions):
        d = 360.0 * k / directions
        for ph in phases:
            got = bisect(lambda x, d=d, ph=ph: push_survived(d, ph, x), 0.0, hi, iters)
            bound = lipm_bound(d, ph, com_height)
            res["pushes"].append({"direction_deg": d, "phase": ph, "impulse_Ns": got, "lipm_bound_Ns": bound,
                                  "ratio": got / bound if bound > 0 else None})
            say(f"push {d:5.1f} deg at phase {ph:.1f}: {got:.2f} N s (LIPM {bound:.2f} N s)")
    heights = bisect(lambda h: walks(6.0, (WALK_SPEED, 0.0, 0.0), terrain="slats", terrain_height=h, seed=1),
                     0.0, 0.03, 3 if quick else 4)
    res["slats_max_height_m"] = heights
    say(f"slats: {heights * 100:.1f} cm")
    ladders = {"forward": [(v, 0.0, 0.0) for v in (0.3, 0.4, 0.5)], "backward": [(-v, 0.0, 0.0) for v in (0.2, 0.3)],
               "lateral": [(0.0, v, 0.0) for v in (0.1, 0.15, 0.2)], "yaw": [(0.0, 0.0, w) for w in (0.5, 0.75, 1.0)]}
    res["speeds"] = {}
    for name, cmds in ladders.items():
        best = 0.0
        for c in cmds:
            if not walks(11.0, c):
                break
            best = max(abs(x) for x in c)
        res["speeds"][name] = best
        say(f"speed {name}: {best}")
    best = 1.0
    for k in (1.1, 1.2, 1.3):
        if not walks(6.0, (WALK_SPEED, 0.0, 0.0), mass_scale=k):
            break
        best = k
    res["mass_scale_max"] = best
    say(f"mass scale: {best}")
    res["wall_s"] = round(time.monotonic() - t0, 1)
    (out_dir / "robustness.json").write_text(json.dumps(res, indent=2))
    (out_dir / "robustness.md").write_text(table(res))
    print(table(res))
    return res


def table(res: dict) -> str:
    phases = sorted({p["phase"] for p in res["pushes"]})
    dirs = sorted({p["direction_deg"] for p in res["pushes"]})
    cell = {(p["direction_deg"], p["phase"]): p for p in res["pushes"]}
    lines = ["| direction | " + " | ".join(f"phase {ph:.1f}" for ph in phases) + " |",
             "|---|" + "---|" * len(phases)]
    for d in dirs:
        row = [f"{cell[(d, ph)]['impulse_Ns']:.2f} ({cell[(d, ph)]['lipm_bound_Ns']:.2f})" for ph in phases]
        lines.append(f"| {d:.0f} deg | " + " | ".join(row) + " |")
    lines.append("")
    lines.append("Largest recoverable 0.1 s push impulse [N s] walking at 0.3 m/s (the LIPM bound with the same "
                 "planner in brackets); 0 deg = forward, 90 deg = left.")
    worst = min(p["impulse_Ns"] for p in res["pushes"]) if res["pushes"] else math.nan
    slats = res.get("slats_max_height_m", 0.0) * 100
    lines.append(f"Worst phase and direction: {worst:.2f} N s. Slats crossed: {slats:.1f} cm. Speeds held 10 s: "
                 f"{res.get('speeds')}. Mass scale walked: {res.get('mass_scale_max')}.")
    return "\n".join(lines) + "\n"
