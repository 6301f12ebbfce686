"""`bruce bench sim`: physics alone in-process, and the sim node in lockstep over DDS."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from bruce_bringup.hold_node import hold_command
from bruce_bringup.launcher import Launcher, node_spec
from bruce_common.params import load_node_params


def percentiles(samples_us) -> dict:
    a = np.asarray(samples_us, dtype=float)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max()), "n": int(a.size)}


def bench_physics(terrain: str, sim_seconds: float, params_dir=None) -> dict:
    from bruce_sim.config import NODE_NAME, SIM_PARAMS
    from bruce_sim.physics import SimPhysics

    path = Path(params_dir) / "sim.yaml" if params_dir else None
    p = load_node_params(NODE_NAME, SIM_PARAMS, path, {"terrain": terrain})
    sim = SimPhysics(p)
    hold = hold_command(params_dir, sim.robot)
    n = int(sim_seconds / sim.control_period)
    tick_us = np.empty(n)
    clock = time.perf_counter
    t_start = clock()
    for k in range(n):
        t0 = clock()
        sim.set_command(hold)
        sim.step()
        sim.sensors()
        tick_us[k] = (clock() - t0) * 1e6
    wall = clock() - t_start
    sim_seconds = sim.time
    import mujoco

    n_raw = 4000
    t0 = clock()
    mujoco.mj_step(sim.model, sim.data, n_raw)
    mj_step_us = (clock() - t0) / n_raw * 1e6
    return {"mj_step_us": mj_step_us,
            "physics_only_real_time_factor": sim.params.physics_dt / (mj_step_us * 1e-6),
            "terrain": terrain, "sim_seconds": sim_seconds, "wall_seconds": wall,
            "real_time_factor": sim_seconds / wall,
            "physics_steps_per_s": n * sim.substeps / wall,
            "control_tick_us": percentiles(tick_us),
            "torso_height_end_m": float(sim.ground_truth().base_pos[2])}


def bench_lockstep(wall_seconds: float, params_dir=None, domain_id: int = 77, warmup: float = 3.0) -> dict:
    import rclpy
    from rclpy.node import Node

    from bruce_tools.monitor import TopicMonitor

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    specs = [node_spec("hold", "bruce_bringup.hold_node", params_dir, use_sim_time=True),
             node_spec("sim", "bruce_sim.node", params_dir,
                       ros_args=["-p", "time_mode:=lockstep", "-p", "lockstep_timeout_s:=0.05"])]
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    launcher = Launcher(specs, env=env, quiet=True)
    launcher.start()
    rclpy.init()
    node = Node("bench_monitor")
    mon = TopicMonitor(node, {"/clock": ("rosgraph_msgs.msg", "Clock"),
                              "/diagnostics": ("diagnostic_msgs.msg", "DiagnosticArray")})
    result = {"wall_seconds": wall_seconds}
    try:
        t_end = time.monotonic() + warmup + 30.0
        while "/clock" not in mon.last and time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
        t_end = time.monotonic() + warmup
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
        diag0 = mon.diagnostics_values()
        s0, w0 = mon.sim_time(), time.monotonic()
        while time.monotonic() - w0 < wall_seconds:
            rclpy.spin_once(node, timeout_sec=0.05)
        s1, w1 = mon.sim_time(), time.monotonic()
        diag1 = mon.diagnostics_values()
        if "/clock" not in mon.last:
            raise RuntimeError("the sim node published no /clock")
        to0 = int(diag0.get("lockstep_timeouts", 0))
        to1 = int(diag1.get("lockstep_timeouts", 0))
        result.update({"sim_wall_ratio": (s1 - s0) / (w1 - w0), "sim_seconds": s1 - s0,
                       "lockstep_timeouts": to1 - to0,
                       "control_rate_hz": (s1 - s0) / (w1 - w0) * 1000.0,
                       "watchdog_trips": int(diag1.get("watchdog_trips", 0)),
                       "dead_nodes": launcher.dead()})
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        launcher.shutdown()
    return result


def run(out: Path, sim_seconds: float = 20.0, lockstep_seconds: float = 20.0, params_dir=None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    results = {"physics": {}, "lockstep_graph": None}
    for terrain in ("flat", "slats", "soft", "sliding"):
        print(f"[bench sim] physics in-process, terrain {terrain}, {sim_seconds:.0f} s of sim time ...", flush=True)
        results["physics"][terrain] = bench_physics(terrain, sim_seconds if terrain == "flat" else sim_seconds / 4,
                                                    params_dir)
    print(f"[bench sim] sim node + PD-hold node in lockstep over DDS, {lockstep_seconds:.0f} s ...", flush=True)
    results["lockstep_graph"] = bench_lockstep(lockstep_seconds, params_dir)
    results["targets"] = {"physics_rtf_flat_min": 20.0, "lockstep_sim_wall_ratio_min": 1.0}
    (out / "sim.json").write_text(json.dumps(results, indent=2))
    flat = results["physics"]["flat"]
    lock = results["lockstep_graph"]
    print(f"bench sim: physics alone {flat['physics_only_real_time_factor']:.1f}x real time "
          f"(mj_step {flat['mj_step_us']:.1f} us), with actuation+sensors {flat['real_time_factor']:.1f}x "
          f"(flat; tick p50 "
          f"{flat['control_tick_us']['p50']:.0f} us, p99 {flat['control_tick_us']['p99']:.0f} us), "
          f"lockstep graph sim/wall {lock['sim_wall_ratio']:.2f}x with {lock['lockstep_timeouts']} timeouts "
          f"-> {out / 'sim.json'}")
    return results
