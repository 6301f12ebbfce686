"""`bruce bench perf`: the graph's performance while walking at 0.3 m/s.

  realtime  the four nodes, the sim paced to the wall clock: per-node tick p50/p99 (from their
            status and diagnostics), the achieved control rate (commands per simulated second),
            the sensor-to-command latency p50/p99 (the sim measures it: command arrival minus
            the stamp of the state it answers) and the WBC's deadline misses
  lockstep  the same graph in lockstep: simulated / wall time
Writes DIR/perf.json.
"""

from __future__ import annotations

import json
import time
from pathlib import Path


def _measure(lockstep: bool, seconds: float, params_dir, log_dir: Path) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from rclpy.node import Node

    from bruce_description.ros_runtime import reliable_qos
    from bruce_msgs.msg import ControllerStatus
    from bruce_msgs.srv import SetMode

    from .cli import _graph_specs
    from .launcher import Launcher

    class A:
        params = params_dir
        viewer = hold = False

    launcher = Launcher(_graph_specs(A, lockstep=lockstep), log_dir=log_dir, quiet=True)
    launcher.start()
    rclpy.init()
    node = Node("bruce_bench_perf")
    diag, status = {}, {}

    def on_diag(arr):
        for st in arr.status:
            diag[st.name] = {kv.key: kv.value for kv in st.values}

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, reliable_qos(10))
    node.create_subscription(ControllerStatus, "controller_status", lambda m: status.__setitem__("wbc", m),
                             reliable_qos(10))
    node.create_subscription(ControllerStatus, "planner/status", lambda m: status.__setitem__("planner", m),
                             reliable_qos(10))
    pub = node.create_publisher(Twist, "cmd_vel", reliable_qos(10))
    set_mode = node.create_client(SetMode, "controller/set_mode")

    def sim_vals():
        return diag.get("bruce_sim: actuators", {})

    try:
        t_end = time.monotonic() + 120.0
        while not (status.get("wbc") and status["wbc"].mode == 1) and time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
        if not status.get("wbc"):
            raise RuntimeError("no /controller_status from the WBC")
        reached_standing = status["wbc"].mode == 1
        while not set_mode.service_is_ready():
            rclpy.spin_once(node, timeout_sec=0.05)
        set_mode.call_async(SetMode.Request(mode=2))
        cmd = Twist()
        cmd.linear.x = 0.3
        t_walk = time.monotonic()
        while time.monotonic() - t_walk < 2.0:  # let the gait start before measuring
            pub.publish(cmd)
            rclpy.spin_once(node, timeout_sec=0.02)
        t_end = time.monotonic() + 30.0
        while "sim_time" not in sim_vals() and time.monotonic() < t_end:
            pub.publish(cmd)
            rclpy.spin_once(node, timeout_sec=0.02)
        v0 = dict(sim_vals())
        if "sim_time" not in v0:
            raise RuntimeError("no diagnostics from the sim")
        misses0 = status["wbc"].deadline_misses
        modes_seen = {int(status["wbc"].mode)}
        t0 = time.monotonic()
        next_print = t0 + 10.0
        while time.monotonic() - t0 < seconds:
            pub.publish(cmd)
            rclpy.spin_once(node, timeout_sec=0.02)
            modes_seen.add(int(status["wbc"].mode))
            if launcher.dead():
                raise RuntimeError(f"node(s) {launcher.dead()} exited")
            if time.monotonic() >= next_print:
                next_print += 10.0
                print(f"  {'lockstep' if lockstep else 'realtime'}: {time.monotonic() - t0:.0f} s, sim "
                      f"{sim_vals().get('sim_time')}", flush=True)
        wall = time.monotonic() - t0
        v1 = dict(sim_vals())
        sim_dt = float(v1["sim_time"]) - float(v0["sim_time"])
        commands = int(v1["accepted_commands"]) - int(v0["accepted_commands"])
        wbc, plan = status["wbc"], status.get("planner")
        est = diag.get("bruce_estimator: state", {})
        ticks_sim = sim_dt * 1000.0
        out = {
            "wall_s": round(wall, 1), "sim_s": round(sim_dt, 2), "sim_per_wall": round(sim_dt / wall, 3),
            "control_rate_hz_per_sim_s": round(commands / sim_dt, 1) if sim_dt > 0 else None,
            "commands_per_wall_s": round(commands / wall, 1),
            "latency_ms_p50": float(v1.get("command_latency_ms_p50", "nan")),
            "latency_ms_p99": float(v1.get("command_latency_ms_p99", "nan")),
            "wbc_tick_us_p50": wbc.tick_time_us, "wbc_tick_us_p99": wbc.tick_time_us_p99,
            "wbc_deadline_misses": int(wbc.deadline_misses - misses0),
            "wbc_deadline_miss_percent": round(100.0 * (wbc.deadline_misses - misses0) / max(commands, 1), 2),
            "wbc_mode_at_end": int(wbc.mode), "wbc_reason_at_end": wbc.reason,
            "planner_qp_us": plan.qp_solve_time_us if plan else None,
            "estimator_update_us_p50": float(est.get("update_us_p50", "nan")),
            "estimator_update_us_p99": float(est.get("update_us_p99", "nan")),
            "sim_watchdog_trips": int(v1.get("watchdog_trips", 0)) - int(v0.get("watchdog_trips", 0)),
            "lockstep_timeouts": int(v1.get("lockstep_timeouts", 0)) - int(v0.get("lockstep_timeouts", 0)),
            "sim_ticks": int(ticks_sim), "reached_standing": reached_standing,
            "modes_seen": sorted(modes_seen),
        }
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        launcher.shutdown()
    return out


def run(out_dir: Path, seconds: float = 60.0, params_dir=None) -> dict:
    out_dir.mkdir(parents=True, exist_ok=True)
    res = {}
    for lockstep in (False, True):
        name = "lockstep" if lockstep else "realtime"
        print(f"bench perf: {name} graph, walking at 0.3 m/s for {seconds:.0f} s of wall time", flush=True)
        res[name] = _measure(lockstep, seconds, params_dir, out_dir / f"logs_{name}")
    (out_dir / "perf.json").write_text(json.dumps(res, indent=2))
    r, lk = res["realtime"], res["lockstep"]
    print(f"bench perf: realtime {r['sim_per_wall']:.2f}x, {r['control_rate_hz_per_sim_s']} commands per sim s, "
          f"latency p50 {r['latency_ms_p50']:.2f} / p99 {r['latency_ms_p99']:.2f} ms, WBC tick p99 "
          f"{r['wbc_tick_us_p99']:.0f} us, deadline misses {r['wbc_deadline_miss_percent']} %; lockstep "
          f"{lk['sim_per_wall']:.3f}x -> {out_dir / 'perf.json'}")
    return res
