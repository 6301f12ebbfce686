#!/usr/bin/env python3
"""docs/benchmarks.md from the benches' JSON: ``python scripts/gen_benchmarks_md.py [BENCH_DIR] > docs/benchmarks.md``.

BENCH_DIR (default bench_out/) holds one directory per bench as ``bruce bench NAME --out BENCH_DIR/NAME``
writes it: NAME.json and meta.json (the command, the commit, the machine). A missing bench is listed as not
measured; nothing here is typed in by hand except the targets, which are the issues' and which the benches
also record. Every table says its mode: in-process (the cores in one process), lockstep (the graph, the sim
waiting for every command) or real time (the graph paced by the wall clock).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _load(d: Path, name: str, file: str | None = None):
    p = d / name / (file or f"{name}.json")
    if not p.exists():
        return None, None
    meta_p = d / name / "meta.json"
    meta = json.loads(meta_p.read_text()) if meta_p.exists() else {}
    return json.loads(p.read_text()), meta


def _src(meta: dict) -> str:
    if not meta:
        return "_source: no meta.json (measured before benches recorded it)_"
    dirty = " + uncommitted changes" if meta.get("dirty") else ""
    return (f"_`{meta.get('command', '?')}`, commit `{meta.get('commit', '?')}`{dirty}, {meta.get('started', '?')}, "
            f"{meta.get('cpu', '?')} ({meta.get('cpus', '?')} CPUs), Python {meta.get('python', '?')}, "
            f"{meta.get('wall_s', '?')} s_")


def _ok(value, target, below=True) -> str:
    if value is None:
        return "n/a"
    met = value < target if below else value >= target
    return "met" if met else "MISSED"


def _f(x, nd=0) -> str:
    return "n/a" if x is None else f"{x:.{nd}f}"


def _ref(r: dict) -> str:
    """The fixed reference workload timed during a measurement (bruce_experiments.machine), p50 / p99 [us]."""
    m = r.get("machine_reference_us")
    return f"{m['p50']:.0f} / {m['p99']:.0f}" if m else "n/a"


MACHINE_NOTE = ("Machine reference: a fixed workload of small numpy products timed between the ticks "
                "(bruce_experiments.machine), p50 / p99 [us]. When this virtual machine runs fast it is about 23 / "
                "50-75 alone, and about 26 / 60 between the planner's or the estimator's ticks and 31 / 65 between "
                "the WBC's (the walk's own use of the caches slows it); the figures beside it scale with it.")


def wbc(d, meta) -> list[str]:
    t = d["targets"]["wbc_tick_p99_us_fastest_backend"]
    out = ["## Whole-body controller tick (in-process)", "", _src(meta), "",
           "Walking at 0.2 m/s in-process; the tick is the controller's whole `tick()`: model update, task "
           "assembly, QP, swing trajectory, swing-leg IK, command.", "",
           f"| backend | tick p50 / p99 / max [us] (target p99 < {t:.0f}) | walking speed [m/s] | "
           "swing tracking p50 / p99 [mm] | QP failures | machine reference [us] |", "|---|---|---|---|---|---|"]
    for name, r in d.items():
        if name == "targets":
            continue
        tk, sw = r["wbc_tick_us"], r["swing_tracking_err_m"]
        out.append(f"| {name} | {tk['p50']:.0f} / {tk['p99']:.0f} / {tk['max']:.0f} ({_ok(tk['p99'], t)}) | "
                   f"{r['forward_velocity_mps']:.3f}{' FELL' if r['fell'] else ''} | "
                   f"{sw['p50'] * 1e3:.1f} / {sw['p99'] * 1e3:.1f} | {r['qp_failures']} | {_ref(r)} |")
    return out + ["", MACHINE_NOTE]


def estimator(d, meta) -> list[str]:
    c, n = d["core"], d["node"]
    t = c.get("target_p99_us", 100.0)
    return ["## Estimator update", "", _src(meta), "",
            "| measure | mode | p50 [us] | p99 [us] | target | machine reference [us] |", "|---|---|---|---|---|---|",
            f"| core update, {c['samples']} recorded sim samples | in-process | {c['update_us']['p50']:.0f} | "
            f"{c['update_us']['p99']:.0f} | p99 < {t:.0f} ({_ok(c['update_us']['p99'], t)}) | {_ref(c)} |",
            *([f"| core update with the CDR read (the node's path, no executor) | in-process | "
               f"{w['p50']:.0f} | {w['p99']:.0f} | p99 < {t:.0f} ({_ok(w['p99'], t)}) | "
               f"{_ref(c['with_message_read'])} |"]
              if (w := c.get("with_message_read", {}).get("update_us")) else []),
            f"| node update with the CDR read, sim at {n['input_rate_hz']:.0f} Hz | real time | "
            f"{n['update_us_p50']:.0f} | {n['update_us_p99']:.0f} | p99 < {t:.0f} ({_ok(n['update_us_p99'], t)}) | - |",
            "", f"The node made {n['estimates_per_sim_second']:.0f} estimates per simulated second at "
            f"{n['input_rate_hz']:.0f} Hz input (the sim and the estimator sharing the two cores).", "", MACHINE_NOTE]


def planner(d, meta) -> list[str]:
    t = d["targets"]["planner_tick_p99_us_fastest_backend"]
    out = ["## Footstep planner tick (in-process)", "", _src(meta), "",
           "Closed-loop LIPM at 0.3 m/s with the paper's four pushes, replanning every 2 ms. The planner tick is the "
           "planner's own (`FootstepPlanner.tick`); until session 12 this bench timed the walker's whole step, "
           "its LIPM integration included (that column).", "",
           f"| backend | planner tick p50 / p99 [us] (target p99 < {t:.0f}) | QP solve p50 / p99 [us] | QP failures | "
           "the walker's step, its LIPM integration included, p50 / p99 [us] | machine reference [us] |",
           "|---|---|---|---|---|---|"]
    for name, r in d["backends"].items():
        pt, qp = r["planner_tick_us"], r["qp_solve_us"]
        ws = r.get("walker_step_us")
        step = f"{ws['p50']:.0f} / {ws['p99']:.0f}" if ws else "n/a"
        out.append(f"| {name} | {pt['p50']:.0f} / {pt['p99']:.0f} ({_ok(pt['p99'], t)}) | {qp['p50']:.0f} / "
                   f"{qp['p99']:.0f} | {r['qp_failures']} | {step} | {_ref(r)} |")
    rec = d.get("lipm_push_recovery_N_s", {})
    if rec:
        out += ["", "Largest 0.1 s push the LIPM walker recovers with this planner [N s] (the step-timing "
                "adaptation against fixed timing, preview of N steps):", "",
                "| preview | forward | backward | left | right |", "|---|---|---|---|---|"]
        for name, r in rec.items():
            out.append(f"| {name} | {r['forward']:.2f} | {r['backward']:.2f} | {r['left']:.2f} | {r['right']:.2f} |")
    return out + ["", MACHINE_NOTE]


def sim(d, meta) -> list[str]:
    t = d["targets"]
    out = ["## Simulation", "", _src(meta), "",
           "| terrain | mj_step [us] | physics alone x real time | + actuation and sensors per control tick: "
           "x real time, tick p50 / p99 [us] |", "|---|---|---|---|"]
    for name, r in d["physics"].items():
        tk = r["control_tick_us"]
        out.append(f"| {name} | {r['mj_step_us']:.1f} | {r['physics_only_real_time_factor']:.1f} | "
                   f"{r['real_time_factor']:.1f}, {tk['p50']:.0f} / {tk['p99']:.0f} |")
    lg = d.get("lockstep_graph")
    if lg:
        out += ["", f"Target: physics alone >= {t['physics_rtf_flat_min']:.0f}x real time on flat ground "
                f"({_ok(d['physics']['flat']['physics_only_real_time_factor'], t['physics_rtf_flat_min'], False)}). "
                f"Sim node + PD-hold node in lockstep over DDS: {lg['sim_wall_ratio']:.2f}x real time "
                f"(target >= {t['lockstep_sim_wall_ratio_min']:.1f}: "
                f"{_ok(lg['sim_wall_ratio'], t['lockstep_sim_wall_ratio_min'], False)}), "
                f"{lg['lockstep_timeouts']} lockstep timeouts."]
    return out


def bus(d, meta) -> list[str]:
    w = d["wire_floor"]
    return ["## BEAR bus (real time, fake chain on a pty)", "", _src(meta), "",
            "| bulk cycles per second (target 1000) | cycle p50 / p99 [us] | wire floor [us] | failed cycles | "
            "retries | driver CPU |", "|---|---|---|---|---|---|",
            f"| {d['bus_rate_hz']:.0f} | {d['cycle_us_p50']:.0f} / {d['cycle_us_p99']:.0f} | {w['wire_time_us']:.0f} "
            f"({w['bytes_out']} + {w['bytes_in']} bytes at 8 Mbaud) | {d['failed_cycles']} | {d.get('retries', 0)} | "
            f"{d['driver_cpu_percent']:.0f} % of a core |", "", f"{d.get('note', '')}."]


def ros(d, meta) -> list[str]:
    out = ["## ROS message costs (real time)", "", _src(meta), ""]
    rows = d.get("cases") or d.get("results") or []
    if not rows:
        return out + ["```", json.dumps(d, indent=1)[:3000], "```"]
    keys = [k for k in rows[0] if not isinstance(rows[0][k], (dict, list))]
    out += ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        out.append("| " + " | ".join(_cell(r.get(k)) for k in keys) + " |")
    return out


def _cell(v) -> str:
    return f"{v:.1f}" if isinstance(v, float) else str(v)


PERF_ROWS = [
    ("reached STANDING / fell", lambda r: f"{r['reached_standing']} / {r['fell']}", None),
    ("simulated / wall time", lambda r: f"{r['sim_per_wall']:.2f}", "lockstep >= 1.0"),
    ("commands per simulated second, % of the rate", lambda r: f"{r['commands_percent_of_rate']:.1f}", ">= 99"),
    ("sensor-to-command latency p50 / p99 [ms]", lambda r: f"{r['latency_ms_p50']:.2f} / {r['latency_ms_p99']:.2f}",
     "p99 < 2"),
    ("latency p99.9 / max [ms]; ticks over 2 ms [%]",
     lambda r: f"{r['latency_ms_p999']:.2f} / {r['latency_ms_max']:.1f}; {r['latency_over_2ms_percent']:.2f}", None),
    ("late commands (the robot ran a period on the previous one) [%]", lambda r: f"{r['late_command_percent']:.1f}",
     None),
    ("WBC deadline misses [%]", lambda r: f"{r['wbc_deadline_miss_percent']:.2f}", "< 0.5"),
    ("WBC tick p50 / p99 [us]", lambda r: f"{r['wbc_tick_us_p50']:.0f} / {r['wbc_tick_us_p99']:.0f}", None),
    ("estimator update p50 / p99 [us]",
     lambda r: f"{r['estimator_update_us_p50']:.0f} / {r['estimator_update_us_p99']:.0f}", None),
    ("CPU per process [% of a core]", lambda r: ", ".join(f"{k} {v:.0f}" for k, v in r["cpu_percent"].items()), None),
    ("sim watchdog trips / lockstep timeouts", lambda r: f"{r['sim_watchdog_trips']} / {r['lockstep_timeouts']}", None),
    ("WBC at the end", lambda r: r["wbc_reason_at_end"], None),
]


def perf(d, meta, title="The graph walking (real time and lockstep)") -> list[str]:
    out = [f"## {title}", "", _src(meta), "",
           f"The graph (sim, bruce-control, state publisher) walking {d['walk_speed_mps']} m/s with "
           f"pushes ({d['pushes']}), {d['seconds']:.0f} s of wall time per run."]
    if d.get("platform"):
        out += ["", "The machine alone, before the graph: a SCHED_FIFO process per CPU that only wakes at the control "
                "period (how late it woke; the floor under the latency):", "",
                "| CPU | late p50 / p99 / p99.9 / max [ms] | wake-ups over 1 ms / over 2 ms per minute |",
                "|---|---|---|"]
        out += [f"| {p['cpu']} | {p['late_ms_p50']:.3f} / {p['late_ms_p99']:.3f} / {p['late_ms_p999']:.3f} / "
                f"{p['late_ms_max']:.1f} | {p['over_1ms_per_min']} / {p['over_2ms_per_min']} |" for p in d["platform"]]
    for rate, runs in d["by_rate"].items():
        modes = [m for m in ("realtime", "lockstep") if m in runs]
        out += ["", f"Control rate {rate} Hz:", "", "| measure | target | " + " | ".join(modes) + " |",
                "|---|---|" + "---|" * len(modes)]
        for label, fn, target in PERF_ROWS:
            cells = []
            for m in modes:
                try:
                    cells.append(fn(runs[m]))
                except (KeyError, TypeError):
                    cells.append("n/a")
            out.append(f"| {label} | {target or ''} | " + " | ".join(cells) + " |")
    return out


def robustness(d, meta) -> list[str]:
    pushes = d["pushes"]
    dirs = sorted({p["direction_deg"] for p in pushes})
    phases = sorted({p["phase"] for p in pushes})
    cell = {(p["direction_deg"], p["phase"]): p for p in pushes}
    out = ["## Push robustness (in-process, sensor noise on)", "", _src(meta), "",
           f"Largest recoverable {d['push_duration_s']} s push impulse [N s] walking {d['walk_speed']} m/s, by push "
           f"direction and gait phase (fraction of T_nom after touchdown), bisection resolution "
           f"{d['resolution_Ns']} N s; in brackets the bound of the LIPM walker with the same planner, pushed in the "
           f"stance of the robot's pushed step ({', '.join(sorted({str(p.get('stance')) for p in pushes}))})"
           + (f" and the same push ({d['lipm_push_duration_s']} s of constant force)." if d.get("lipm_push_duration_s")
              else " (an instantaneous impulse)."), "",
           "| direction | " + " | ".join(f"phase {ph:.1f}" for ph in phases) + " |", "|---|" + "---|" * len(phases)]
    for a in dirs:
        out.append(f"| {a:.0f} deg | " + " | ".join(
            f"{cell[(a, ph)]['impulse_Ns']:.2f} ({cell[(a, ph)]['lipm_bound_Ns']:.2f})" if (a, ph) in cell else ""
            for ph in phases) + " |")
    worst = min(pushes, key=lambda p: p["impulse_Ns"])
    near = sum(p["impulse_Ns"] >= 0.8 * p["lipm_bound_Ns"] for p in pushes)
    out += ["", f"{near} of {len(pushes)} cells at >= 80 % of the LIPM bound (target 36 of 40). "
            f"Worst cell {worst['impulse_Ns']:.2f} N s ({worst['direction_deg']:.0f} deg, phase "
            f"{worst['phase']:.1f}; target >= 2.0, the paper 1.2; the LIPM walker's own bound there "
            f"{worst['lipm_bound_Ns']:.2f}). Slats crossed (the bench's one-seed bisection): "
            + (f"{100 * d['slats_max_height_m']:.1f} cm" if d.get("slats_max_height_m") is not None else "-")
            + f"; mass scale walked: {d.get('mass_scale_max')}."]
    return out


def fakehw(d, meta) -> list[str]:
    return ["## Fake hardware (real time)", "", _src(meta), "",
            f"`bruce launch fake-hw` under the scripted user: STANDING {d.get('stand_s', '?')} s, then WALKING "
            f"{d.get('walk_s', '?')} s on /cmd_vel at {d.get('cmd', '?')}.", "",
            "| reached STANDING | walked [s] | distance [m] | mode at the end | failed | dead nodes |",
            "|---|---|---|---|---|---|",
            f"| {d.get('reached_standing')} | {_f(d.get('walked_s'), 1)} | {_f(d.get('distance_m'), 2)} | "
            f"{d.get('mode_at_end')} | {d.get('failed')} | {d.get('dead_nodes')} |"]


def _perf_as(title: str):
    return lambda d, meta: perf(d, meta, title)


SECTIONS = [  # (directory, file, renderer); perf_normal / perf_nopin: optional side runs of the same bench
    ("perf", None, perf),
    ("perf_1000", "perf.json", _perf_as("The graph walking at 500 and 1000 Hz (an earlier run, lockstep pinned)")),
    ("perf_normal", "perf.json", _perf_as("The graph walking on the normal scheduler (sched_fifo_priority: 0 for "
                                          "the sim and bruce-control)")),
    ("perf_nopin", "perf.json", _perf_as("The graph walking, unpinned (cpu_affinity [] everywhere)")),
    ("wbc", None, wbc), ("estimator", None, estimator), ("planner", None, planner),
    ("sim", None, sim), ("ros", None, ros), ("bus", None, bus), ("fakehw", None, fakehw),
    ("robustness", None, robustness),
]


def main(argv: list[str]) -> int:
    d = Path(argv[0]) if argv else ROOT / "bench_out"
    lines = ["# Benchmarks", "",
             f"Generated by `scripts/gen_benchmarks_md.py` from `{d.name}/*/` (each bench's JSON and meta.json); "
             "do not edit by hand. Re-measure with `bruce bench NAME --out bench_out/NAME`, one bench at a time "
             "(two at once on two cores measure each other). Modes: **in-process** (the cores in one process, "
             "no DDS), **lockstep** (the graph, the sim waiting for each command: says nothing about real time), "
             "**real time** (the graph paced by the wall clock).", ""]
    for name, file, render in SECTIONS:
        data, meta = _load(d, name, file)
        if data is None:
            if not name.startswith("perf_"):
                lines += [f"## {name}", "", f"Not measured (no `{name}/` in {d.name}).", ""]
            continue
        lines += render(data, meta) + [""]
    sys.stdout.write("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
