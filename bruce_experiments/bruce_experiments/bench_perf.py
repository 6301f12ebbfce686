"""`bruce bench perf`: the graph as it runs (bruce-control + bruce-sim), walking at 0.3 m/s with the paper's
four pushes (12 N for 0.1 s at 2, 4, 6, 8 s: left, right, forward, backward, repeated every 10 s).

  realtime  the sim paced to the wall clock at ``control_rate_hz``: commands per simulated second, the
            sensor-to-command latency (wall clock: sensors of tick k published -> the command stamped t_k
            received, measured by the sim), late commands (a command not there when the next tick's
            physics starts: the robot ran that period on the previous one), the controller's callback over
            its period (WBC deadline misses), each process's CPU share, and whether it fell
  lockstep  the same graph in lockstep: simulated / wall time
  platform  first, the machine alone: how late a SCHED_FIFO process that does nothing else wakes at the
            control period, on every CPU (the floor under the latency; ``platform_wakeups``)
per control rate (``rates``). The latency percentiles are over every tick of the run (the sim's histogram). Writes
DIR/perf.json (keys: platform, realtime / lockstep per rate) and a summary. Where a latency tail comes from, tick
by tick: the ``trace_file`` parameters and ``scripts/trace_latency.py``.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

WALK_SPEED = 0.3
PUSHES = ((0.0, 12.0, 2.0), (0.0, -12.0, 4.0), (12.0, 0.0, 6.0), (-12.0, 0.0, 8.0))  # (fx, fy, t in cycle)
PUSH_DURATION = 0.1
PUSH_CYCLE_S = 10.0
STAND_S = 1.0  # standing before walking [s of sim time]
FALL_HEIGHT = 0.2  # [m] torso below this: fallen


PLATFORM_S = 20.0  # [s] of the machine-alone wake-up measurement


def _wakeups(cpu: int, seconds: float, period_s: float, prio: int) -> dict:
    """One process pinned to ``cpu``, under SCHED_FIFO ``prio`` if the system grants it, sleeping to absolute
    deadlines ``period_s`` apart for ``seconds``: how late it woke [ms]."""
    import numpy as np

    os.sched_setaffinity(0, {cpu})
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
        fifo = prio > 0
    except (OSError, ValueError):
        fifo = False
    n = int(seconds / period_s)
    late = np.empty(n)
    clock = time.perf_counter
    t = clock()
    for i in range(n):
        t += period_s
        d = t - clock()
        if d > 0:
            time.sleep(d)
        late[i] = clock() - t
    ms = late * 1e3
    return {"cpu": cpu, "sched_fifo": fifo, "wakeups": n, "late_ms_p50": round(float(np.percentile(ms, 50)), 3),
            "late_ms_p99": round(float(np.percentile(ms, 99)), 3),
            "late_ms_p999": round(float(np.percentile(ms, 99.9)), 3), "late_ms_max": round(float(ms.max()), 2),
            "over_1ms_per_min": round(float((ms > 1.0).sum()) * 60.0 / seconds, 1),
            "over_2ms_per_min": round(float((ms > 2.0).sum()) * 60.0 / seconds, 1)}


def platform_wakeups(seconds: float = PLATFORM_S, rate_hz: float = 500.0) -> list:
    """The machine alone, before any graph (a cyclictest in Python): on every CPU at once, a process that does
    nothing but wake at the control period under the control loops' SCHED_FIFO priority. Its lateness is the floor
    under the graph's sensor-to-command latency, which takes four such wake-ups (the two processes' DDS threads
    and executors) each tick: a machine that stalls a CPU for milliseconds (here: a virtual machine, whose
    host deschedules a virtual CPU) shows it here first."""
    from concurrent.futures import ProcessPoolExecutor

    from bruce_common.params import FIFO_PRIORITY

    cpus = sorted(os.sched_getaffinity(0))
    with ProcessPoolExecutor(len(cpus)) as pool:
        futures = [pool.submit(_wakeups, c, seconds, 1.0 / rate_hz, FIFO_PRIORITY) for c in cpus]
        return [f.result() for f in futures]


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as fh:
        f = fh.read().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def _measure(lockstep: bool, rate: float, seconds: float, params_dir, log_dir: Path) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist, Vector3
    from nav_msgs.msg import Odometry
    from rclpy.node import Node

    from bruce_bringup.graph import GraphOptions, graph_specs
    from bruce_bringup.launcher import Launcher
    from bruce_common.ros_runtime import reliable_qos
    from bruce_msgs.msg import ControllerStatus
    from bruce_msgs.srv import ApplyPush, SetMode

    opts = GraphOptions(params=params_dir, lockstep=lockstep, extra_ros_args=["-p", f"control_rate_hz:={rate}"])
    launcher = Launcher(graph_specs(opts), log_dir=log_dir, quiet=True)
    launcher.start()
    rclpy.init()
    node = Node("bruce_bench_perf")
    diag, status, truth = {}, {}, {}

    def on_diag(arr):
        for st in arr.status:
            diag[st.name] = {kv.key: kv.value for kv in st.values}

    def on_truth(m):
        truth["t"] = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        truth["z"] = m.pose.pose.position.z

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, reliable_qos(10))
    node.create_subscription(ControllerStatus, "controller_status", lambda m: status.__setitem__("wbc", m),
                             reliable_qos(10))
    node.create_subscription(Odometry, "sim/ground_truth", on_truth, reliable_qos())
    pub = node.create_publisher(Twist, "cmd_vel", reliable_qos(10))
    set_mode = node.create_client(SetMode, "controller/set_mode")
    push = node.create_client(ApplyPush, "sim/apply_push")
    cmd = Twist()
    cmd.linear.x = WALK_SPEED

    def spin(dt=0.01):
        rclpy.spin_once(node, timeout_sec=dt)
        if launcher.dead():
            raise RuntimeError(f"node(s) {launcher.dead()} exited")

    def sim_vals():
        return dict(diag.get("bruce_sim: actuators", {}))

    out = {"control_rate_hz": rate, "mode": "lockstep" if lockstep else "realtime"}
    try:
        t_end = time.monotonic() + 120.0
        def standing():
            return bool(status.get("wbc") and status["wbc"].mode == ControllerStatus.MODE_STANDING)

        while not (standing() and truth.get("t", 0.0) >= STAND_S) and time.monotonic() < t_end:
            spin(0.05)
        out["reached_standing"] = standing()
        if not out["reached_standing"]:
            out["wbc_reason_at_end"] = status["wbc"].reason if status.get("wbc") else "no status"
            return out
        while not (set_mode.service_is_ready() and push.service_is_ready()):
            spin(0.05)
        set_mode.call_async(SetMode.Request(mode=ControllerStatus.MODE_WALKING))
        truth["walk_t"] = truth["t"]
        while "sim_time" not in sim_vals():
            spin()
        v0, c0 = sim_vals(), {n: _cpu_seconds(p.pid) for n, p in launcher.procs.items()}
        misses0 = int(diag.get("bruce_wbc: controller", {}).get("deadline_misses", 0))
        t0 = time.monotonic()
        pushes = [(truth["walk_t"] + k * PUSH_CYCLE_S + t, fx, fy) for k in range(int(1e3)) for fx, fy, t in PUSHES]
        next_print, fell = t0 + 10.0, False
        while time.monotonic() - t0 < seconds:
            pub.publish(cmd)
            spin(0.01)
            if pushes and truth.get("t", 0.0) >= pushes[0][0] - 0.002:
                _t, fx, fy = pushes.pop(0)
                push.call_async(ApplyPush.Request(force=Vector3(x=fx, y=fy, z=0.0), duration=PUSH_DURATION))
            if truth.get("z", 1.0) < FALL_HEIGHT:
                fell = True
                break
            if time.monotonic() >= next_print:
                next_print += 10.0
                print(f"  {out['mode']} {rate:.0f} Hz: {time.monotonic() - t0:.0f} s, sim {truth.get('t', 0):.1f} s",
                      flush=True)
        wall = time.monotonic() - t0
        c1 = {n: _cpu_seconds(p.pid) for n, p in launcher.procs.items()}
        t_diag = time.monotonic() + 2.5  # the newest 1 Hz diagnostics
        while time.monotonic() < t_diag:
            spin(0.05)
        v1 = sim_vals()
        wbc_diag = diag.get("bruce_wbc: controller", {})
        est_diag = diag.get("bruce_estimator: state", {})
        sim_dt = float(v1["sim_time"]) - float(v0["sim_time"])
        ticks = int(v1["ticks"]) - int(v0["ticks"])
        commands = int(v1["accepted_commands"]) - int(v0["accepted_commands"])
        late = int(v1.get("late_commands", 0)) - int(v0.get("late_commands", 0))
        misses = int(wbc_diag.get("deadline_misses", 0)) - misses0
        wbc = status["wbc"]
        out.update({
            "fell": fell, "wall_s": round(wall, 1), "sim_s": round(sim_dt, 2), "sim_per_wall": round(sim_dt / wall, 3),
            "control_rate_hz_per_sim_s": round(commands / sim_dt, 1) if sim_dt > 0 else None,
            "commands_percent_of_rate": round(100.0 * commands / (sim_dt * rate), 2) if sim_dt > 0 else None,
            "latency_ms_p50": float(v1.get("command_latency_ms_p50", "nan")),
            "latency_ms_p99": float(v1.get("command_latency_ms_p99", "nan")),
            "latency_ms_p999": float(v1.get("command_latency_ms_p999", "nan")),
            "latency_ms_max": float(v1.get("command_latency_ms_max", "nan")),
            "latency_over_2ms_percent": round(100.0 * int(v1.get("command_latency_over_2ms", 0))
                                              / max(int(v1.get("command_latency_samples", 0)), 1), 3),
            "late_command_percent": round(100.0 * late / max(ticks, 1), 2),
            "wbc_deadline_misses": misses, "wbc_deadline_miss_percent": round(100.0 * misses / max(ticks, 1), 2),
            "wbc_tick_us_p50": float(wbc_diag.get("tick_us_p50", "nan")),
            "wbc_tick_us_p99": float(wbc_diag.get("tick_us_p99", "nan")),
            "wbc_callback_us_p50": float(wbc_diag.get("callback_us_p50", "nan")),
            "wbc_callback_us_p99": float(wbc_diag.get("callback_us_p99", "nan")),
            "estimator_update_us_p50": float(est_diag.get("update_us_p50", "nan")),
            "estimator_update_us_p99": float(est_diag.get("update_us_p99", "nan")),
            "cpu_percent": {n: round(100.0 * (c1[n] - c0[n]) / wall, 1) for n in c0},
            "sim_watchdog_trips": int(v1.get("watchdog_trips", 0)) - int(v0.get("watchdog_trips", 0)),
            "lockstep_timeouts": int(v1.get("lockstep_timeouts", 0)) - int(v0.get("lockstep_timeouts", 0)),
            "wbc_mode_at_end": int(wbc.mode), "wbc_reason_at_end": wbc.reason,
        })
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        launcher.shutdown()
    return out


def run(out_dir: Path, seconds: float = 60.0, params_dir=None, rates="500,1000") -> dict:
    out_dir.mkdir(parents=True, exist_ok=True)
    rate_list = [float(r) for r in str(rates).split(",")]
    res = {"seconds": seconds, "walk_speed_mps": WALK_SPEED, "pushes": "paper's four, every 10 s", "by_rate": {}}
    print(f"bench perf: the machine alone, {PLATFORM_S:.0f} s of wake-ups at {rate_list[0]:.0f} Hz on every CPU",
          flush=True)
    res["platform"] = platform_wakeups(PLATFORM_S, rate_list[0])
    for p in res["platform"]:
        print(f"  CPU {p['cpu']}: late p50 {p['late_ms_p50']:.3f} / p99 {p['late_ms_p99']:.3f} / p99.9 "
              f"{p['late_ms_p999']:.3f} / max {p['late_ms_max']:.1f} ms, {p['over_2ms_per_min']} wake-ups/min over 2 ms"
              f"{'' if p['sched_fifo'] else ' (normal scheduler: SCHED_FIFO refused)'}", flush=True)
    for rate in rate_list:
        r = {}
        for lockstep in (False, True):
            name = "lockstep" if lockstep else "realtime"
            print(f"bench perf: {name} graph at {rate:.0f} Hz, walking at {WALK_SPEED} m/s with pushes for "
                  f"{seconds:.0f} s of wall time", flush=True)
            r[name] = _measure(lockstep, rate, seconds, params_dir, out_dir / f"logs_{name}_{rate:.0f}")
        res["by_rate"][f"{rate:.0f}"] = r
    first = res["by_rate"][f"{rate_list[0]:.0f}"]
    res["realtime"], res["lockstep"] = first["realtime"], first["lockstep"]  # the default rate, at the top level
    (out_dir / "perf.json").write_text(json.dumps(res, indent=2))
    for rate, r in res["by_rate"].items():
        rt, lk = r["realtime"], r["lockstep"]
        if not rt.get("reached_standing"):
            print(f"bench perf {rate} Hz: realtime never stood ({rt.get('wbc_reason_at_end')})")
            continue
        print(f"bench perf {rate} Hz: realtime {'FELL' if rt['fell'] else 'upright'}, "
              f"{rt['commands_percent_of_rate']} % of the rate, latency p50 {rt['latency_ms_p50']:.2f} / p99 "
              f"{rt['latency_ms_p99']:.2f} ms, late {rt['late_command_percent']} %, WBC misses "
              f"{rt['wbc_deadline_miss_percent']} %, CPU {rt['cpu_percent']}; lockstep {lk.get('sim_per_wall')}x "
              f"-> {out_dir / 'perf.json'}")
    return res
