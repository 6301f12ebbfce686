"""Where the sensor-to-command latency goes, tick by tick, from the event traces of the sim and bruce-control
(their ``trace_file`` parameter; both use CLOCK_MONOTONIC, so the two traces share one time axis).

    python scripts/trace_latency.py SIM.npz CTRL.npz [--out DIR] [--over-ms 2.0]

Per tick k (key: its stamp), the latency (sensors published -> the command received by the sim) is split into
  to_ctrl    sim publishes the joint state -> bruce-control's joint-state callback starts (DDS, the wake-up)
  compute    that callback -> the command published (estimate + WBC tick + message)
  to_sim     the command published -> the sim's command callback (DDS, the wake-up, the sim's own work)
and, for the ticks over ``--over-ms``, which segment holds most of it and what held it back (``_cause``). A
stall of the machine (a CPU that does not run anything of ours for milliseconds, e.g. the hypervisor's) shows
as a to_ctrl or to_sim gap with no work behind it. Writes DIR/trace_latency.json (p50/p99/max per segment,
the over-threshold ticks by segment and cause) and a plot DIR/trace_latency.png; prints a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from bruce_common.timing import (
    CTRL_CMD,
    CTRL_CONTACTS,
    CTRL_END,
    CTRL_IMU,
    CTRL_JOINTS,
    GC_END,
    GC_START,
    JOB_END,
    JOB_START,
    SIM_CMD,
    SIM_PUB,
    SIM_TICK,
)

SEGMENTS = ("to_ctrl", "compute", "to_sim")
CAUSES = ("gc", "report", "control_behind", "sim_busy", "stall")


def _spans(z, start: int, end: int) -> np.ndarray:
    """[t_start, t_end] of the start/end event pairs (housekeeping jobs, collections) of one trace."""
    out, open_t = [], None
    for c, t in zip(z["code"], z["t"]):
        if c == start:
            open_t = t
        elif c == end and open_t is not None:
            out.append((open_t, t))
            open_t = None
    return np.array(out).reshape(-1, 2)


def _overlaps(spans: np.ndarray, a: float, b: float) -> bool:
    return bool(spans.size) and bool(np.any((spans[:, 0] < b) & (spans[:, 1] > a)))


def _cause(k, pub, cmd, recv, ctrl_t, busy_after, sim_ticks, gc, jobs) -> str:
    """What held tick k back (the first that applies): a garbage collection or a report (housekeeping job) of
    either process inside its latency; bruce-control still on an earlier tick when its sensors came; the sim
    running the next tick's physics before it took the command; else a stall (a gap with nothing of ours
    running, where one side was due to act: the machine's)."""
    a, b = pub[k], recv[k]
    if any(_overlaps(g, a, b) for g in gc):
        return "gc"
    if any(_overlaps(j, a, b) for j in jobs):
        return "report"
    i = np.searchsorted(ctrl_t, a)  # the control's last event before the sensors: still working on a tick?
    if i > 0 and busy_after[i - 1]:
        return "control_behind"
    if np.any((sim_ticks > cmd[k]) & (sim_ticks < b)):
        return "sim_busy"
    return "stall"


def _events(path: str, code: int) -> dict:
    z = np.load(path)
    sel = z["code"] == code
    return dict(zip(z["key"][sel].tolist(), z["t"][sel].tolist()))


def analyse(sim_path: str, ctrl_path: str, over_ms: float) -> dict:
    pub, recv = _events(sim_path, SIM_PUB), _events(sim_path, SIM_CMD)
    js, cmd = _events(ctrl_path, CTRL_JOINTS), _events(ctrl_path, CTRL_CMD)
    keys = sorted(k for k in pub if k in recv and k in js and k in cmd)
    if not keys:
        raise SystemExit("no tick in both traces (were both trace_file parameters set, and the run long enough?)")
    t = np.array([[pub[k], js[k], cmd[k], recv[k]] for k in keys])
    seg = np.diff(t, axis=1) * 1e3  # [ms] to_ctrl, compute, to_sim
    total = (t[:, 3] - t[:, 0]) * 1e3
    z = np.load(sim_path)
    dl = z["code"] == SIM_TICK
    wake = (z["t"][dl] - z["key"][dl] * 1e-9) * 1e3  # the sim's own wake-up lateness past its deadline [ms]
    over = total > over_ms
    worst = np.argmax(seg[over], axis=1) if over.any() else np.array([], int)
    c = np.load(ctrl_path)
    order = np.argsort(c["t"], kind="stable")
    ctrl_t, ctrl_code = c["t"][order], c["code"][order]
    # an event after which bruce-control is still busy: anything but a finished tick, report or collection, or
    # the arrival of this tick's own IMU or foot switches (published just before its joint state)
    busy_after = ~np.isin(ctrl_code, (CTRL_END, JOB_END, GC_END, CTRL_IMU, CTRL_CONTACTS))
    sim_ticks = z["t"][dl]
    gc = [_spans(z, GC_START, GC_END), _spans(c, GC_START, GC_END)]
    jobs = [_spans(z, JOB_START, JOB_END), _spans(c, JOB_START, JOB_END)]
    causes = [_cause(k, pub, cmd, recv, ctrl_t, busy_after, sim_ticks, gc, jobs)
              for k, o in zip(keys, over) if o]

    def stats(x):
        return {"p50": round(float(np.percentile(x, 50)), 3), "p99": round(float(np.percentile(x, 99)), 3),
                "p999": round(float(np.percentile(x, 99.9)), 3), "max": round(float(x.max()), 3)}

    return {
        "ticks": len(keys), "over_ms": over_ms,
        "latency_ms": stats(total),
        "segments_ms": {s: stats(seg[:, i]) for i, s in enumerate(SEGMENTS)},
        "sim_wakeup_late_ms": stats(wake) if wake.size else None,
        "over": {"ticks": int(over.sum()), "percent": round(100.0 * over.mean(), 3),
                 "largest_segment": {s: int((worst == i).sum()) for i, s in enumerate(SEGMENTS)},
                 "cause": {c: causes.count(c) for c in CAUSES}},
        "_series": (t[:, 0] - t[0, 0], seg, total),
    }


def plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, seg, total = res["_series"]
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    ax[0].plot(t, total, ".", ms=2, label="latency")
    ax[0].axhline(res["over_ms"], color="r", lw=0.8)
    ax[0].set_ylabel("sensors -> command [ms]")
    ax[0].set_yscale("log")
    for i, s in enumerate(SEGMENTS):
        ax[1].plot(t, seg[:, i], ".", ms=2, label=s)
    ax[1].set_yscale("log")
    ax[1].set_ylabel("segment [ms]")
    ax[1].set_xlabel("wall time [s]")
    ax[1].legend(loc="upper right", markerscale=4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sim")
    ap.add_argument("ctrl")
    ap.add_argument("--out", default=".")
    ap.add_argument("--over-ms", type=float, default=2.0)
    a = ap.parse_args(argv)
    res = analyse(a.sim, a.ctrl, a.over_ms)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    plot(res, out / "trace_latency.png")
    res.pop("_series")
    (out / "trace_latency.json").write_text(json.dumps(res, indent=1))
    lat, o = res["latency_ms"], res["over"]
    segs = ", ".join(f"{s} p99 {v['p99']:.2f}" for s, v in res["segments_ms"].items())
    print(f"trace_latency: {res['ticks']} ticks, latency p50 {lat['p50']:.2f} / p99 {lat['p99']:.2f} / max "
          f"{lat['max']:.1f} ms; {segs} ms; over {a.over_ms} ms: {o['ticks']} ticks ({o['percent']} %), "
          f"largest segment {o['largest_segment']}, cause {o['cause']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
