"""The `bruce` command line.

  bruce demo              the main job: the graph on the MuJoCo robot, with a live summary
  bruce scenario          one scenario (commands, pushes, terrain, ...) -> DIR/metrics.json, DIR/fig4.png
  bruce record -o BAG     record topics into a rosbag2-style MCAP bag; bruce play BAG replays it
  bruce plot BAG --out P  the Fig. 4-style plot from a bag
  bruce teleop            keyboard teleoperation on /cmd_vel; bruce status: live view of the graph
  bruce calibrate         measure the planner's velocity calibration (vel_scale, vel_offset)
  bruce sweep FILE.yaml   many in-process scenarios fanned out on local workers or a Dask cluster
  bruce sysid run|fit     system identification (excitation, hung-robot data, eq. 1) -> DIR/sysid.json
  bruce launch sim|hw|fake-hw   start the graph (sim, estimator, controller) until Ctrl-C
  bruce bench sim         sim benchmarks -> DIR/sim.json
  bruce bench estimator   estimator benchmarks -> DIR/estimator.json
  bruce bench planner     planner benchmarks and the LIPM push table -> DIR/planner.json
  bruce bench wbc         WBC tick per backend while walking -> DIR/wbc.json
  bruce bench robustness  push impulses vs the LIPM bound, slats, speeds, mass -> DIR/robustness.json
  bruce bench perf        the graph walking: tick times, control rate, latency, misses -> DIR/perf.json
  bruce bench bus         BEAR driver node on the fake robot: cycle time, CPU, wire floor -> DIR/bus.json
  bruce bench ros         CPU per received and published message, per type, executor and QoS -> DIR/ros.json
  bruce bag reindex BAG   make a killed recording readable again (rebuilds its index and metadata.yaml)
  bruce chaos             faults and bad input injected into the graph -> DIR/chaos.md (the README's table)
  bruce bear check --port P   read-only start-up check of a real BEAR bus (changes nothing)
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from bruce_bringup.launcher import Launcher
from bruce_common.rosenv import apply_ros_env_defaults


def _graph_options(args, lockstep: bool, profile: str = "sim"):
    """The launch profile's graph options from the command line (bruce_bringup.graph)."""
    from bruce_bringup.graph import GraphOptions

    return GraphOptions(profile=profile, params=args.params, lockstep=lockstep, hold=getattr(args, "hold", False),
                        record=getattr(args, "record", None), namespace=getattr(args, "namespace", None),
                        remap=list(getattr(args, "remap", None) or []), viewer=getattr(args, "viewer", False),
                        fake_dir=getattr(args, "fake_dir", None), compose=not getattr(args, "no_compose", False),
                        foxglove=getattr(args, "foxglove", False),
                        foxglove_host=getattr(args, "foxglove_host", "127.0.0.1"),
                        foxglove_port=getattr(args, "foxglove_port", 8765))


def _graph_specs(args, lockstep: bool, profile: str = "sim") -> list:
    from bruce_bringup.graph import graph_specs

    return graph_specs(_graph_options(args, lockstep, profile))


# The main job's scripted tour (t_from, v_x, v_y, w_z): the paper's push experiment (0.3 m/s,
# 12 N x 0.1 s to the left, right, forward and backward at 2, 4, 6, 8 s), then sideways and turning.
DEMO_TOUR = [(0.0, 0.3, 0.0, 0.0), (9.0, 0.0, 0.1, 0.0), (11.0, 0.0, 0.0, 0.5), (13.0, 0.0, 0.0, 0.0)]


def cmd_tour(args) -> int:
    """The main job: the scripted tour with the paper's pushes on the full graph, recorded."""
    from . import scenario as scn

    out = Path(args.out)
    sc = scn.Scenario(duration=15.0, commands=DEMO_TOUR, pushes=scn.demo_pushes(), walk_at=1.0, stand_at=13.5)
    bag = out / "bag"
    if bag.exists():
        import shutil

        shutil.rmtree(bag)
    print("bruce demo: the full graph on the MuJoCo robot (sim in lockstep, estimator, planner, whole-body "
          "controller, recorder): stand 1 s; walk 0.3 m/s with the paper's four 12 N x 0.1 s pushes at 2, 4, 6, "
          "8 s; sideways 0.1 m/s; turn 0.5 rad/s; stand. Simulated time; about 20 s of wall time here.", flush=True)
    m = scn.run(sc, out, mode="graph", params_dir=args.params, quiet=False, record=bag,
                title="bruce demo: tour with the paper's four pushes (graph, lockstep)")
    print("bruce demo summary:")
    print(f"  {'FELL' if m['fell'] else 'upright'}; {m['steps']} steps, step durations "
          f"{m['min_step_duration_s']:.3f}..{m['max_step_duration_s']:.3f} s; distance ({m['distance_m'][0]:.2f}, "
          f"{m['distance_m'][1]:.2f}) m; max tilt {m['max_tilt_deg']:.1f} deg; {m['wall_s']:.0f} s wall")
    for g in m["velocity_segments"]:
        print(f"  command {tuple(round(v, 2) for v in g['cmd'])} -> measured "
              f"{tuple(round(v, 3) for v in g['measured'])} (t {g['t0']:.1f}-{g['t1']:.1f} s)")
    print(f"  estimator vs truth: orientation max {m['est_orientation_err_deg_max']:.2f} deg, velocity RMS "
          f"{m['est_vel_err_rms_mps']:.3f} m/s; WBC tick p99 {m['wbc_tick_us_p99']:.0f} us, QP failures "
          f"{m['qp_failures']}; modes {[scn_mode for _t, scn_mode in m['modes']]}")
    print(f"  files: {out / 'metrics.json'}, {out / 'fig4.png'}, bag {bag}")
    if not args.no_video:
        try:
            from .bagplot import video_from_bag

            print(f"  video: {video_from_bag(bag, out / 'demo.gif')}")
        except Exception as exc:  # noqa: BLE001 - rendering is optional (no OpenGL platform)
            print(f"  video: not rendered ({exc})")
    return 1 if m["fell"] else 0


def cmd_demo(args) -> int:
    if not (args.simple or args.hold):
        return cmd_tour(args)
    return cmd_walk_demo(args)


def cmd_walk_demo(args) -> int:
    """Stand, walk forward at --vx, stop and stand again, on the full graph; then a summary."""
    import rclpy
    from geometry_msgs.msg import Twist
    from rclpy.node import Node

    from bruce_common.ros_runtime import reliable_qos
    from bruce_msgs.msg import ControllerStatus
    from bruce_msgs.srv import SetMode
    from bruce_tools.monitor import TopicMonitor

    walk = not args.hold
    plan = (f"stand {args.stand:.0f} s, walk at {args.vx:.2f} m/s for {args.walk:.0f} s, stand again"
            if walk else f"stand under a joint-PD hold for {args.walk + 2 * args.stand:.0f} s")
    print(f"bruce demo: the MuJoCo robot ({'real-time' if args.realtime else 'lockstep'}) with the estimator, "
          f"{'planner and whole-body controller' if walk else 'and bruce-hold'}: {plan} (simulated time).",
          flush=True)
    launcher = Launcher(_graph_specs(args, lockstep=not args.realtime), log_dir=args.log_dir,
                        quiet=not args.verbose)
    launcher.start()
    rclpy.init()
    node = Node("bruce_demo")
    mon = TopicMonitor(node)
    mon.add("/footstep_plan", ("bruce_msgs.msg", "FootstepPlan"))
    cmd_pub = node.create_publisher(Twist, "cmd_vel", reliable_qos(10))
    set_mode = node.create_client(SetMode, "controller/set_mode")
    code, phase, x_start, t_walk = 0, "standing", None, None
    t_end = args.stand * 2 + args.walk
    try:
        t_wall0 = time.monotonic()
        next_print = t_wall0 + 1.0
        while True:
            rclpy.spin_once(node, timeout_sec=0.02)
            t = mon.sim_time()
            gt = mon.last.get("/sim/ground_truth")
            if walk and phase == "standing" and t >= args.stand and set_mode.service_is_ready():
                set_mode.call_async(SetMode.Request(mode=ControllerStatus.MODE_WALKING))
                phase, t_walk = "walking", t
                x_start = gt.pose.pose.position.x if gt else 0.0
                print(f"--- t = {t:.2f} s (sim): WALKING at {args.vx:.2f} m/s", flush=True)
            if phase == "walking":
                msg = Twist()
                msg.linear.x = args.vx
                cmd_pub.publish(msg)
                if t >= t_walk + args.walk:
                    set_mode.call_async(SetMode.Request(mode=ControllerStatus.MODE_STANDING))
                    cmd_pub.publish(Twist())
                    phase = "stopping"
                    x_walked = (gt.pose.pose.position.x if gt else 0.0) - x_start
                    print(f"--- t = {t:.2f} s (sim): STANDING requested after {x_walked:.3f} m", flush=True)
            if t >= t_end:
                break
            if time.monotonic() >= next_print:
                next_print += 1.0
                mon.update_rates()
                print(f"--- t = {t:.2f} s sim, {time.monotonic() - t_wall0:.0f} s wall ---")
                print("\n".join(mon.summary_lines()), flush=True)
            if launcher.dead():
                print(f"bruce demo: node(s) {launcher.dead()} exited; stopping everything", file=sys.stderr)
                code = 1
                break
            if time.monotonic() - t_wall0 > args.wall_timeout:
                print(f"bruce demo: wall-clock timeout after {args.wall_timeout:.0f} s", file=sys.stderr)
                code = 1
                break
            if gt is not None and gt.pose.pose.position.z < 0.2:
                print("bruce demo: the robot fell", file=sys.stderr)
                code = 1
                break
        gt = mon.last.get("/sim/ground_truth")
        diag = mon.diagnostics_values()
        rs = mon.last.get("/robot_state")
        cs = mon.last.get("/controller_status")
        fp = mon.last.get("/footstep_plan")
        up = gt is not None and gt.pose.pose.position.z > 0.3
        est_ok = rs is not None and rs.valid
        dist = (gt.pose.pose.position.x - x_start) if (gt and x_start is not None) else 0.0
        walked = (not walk) or dist > 0.3 * args.vx * args.walk
        ctrl = "hold" if args.hold else (cs.reason if cs else "NO STATUS")
        print(f"bruce demo summary: sim time {mon.sim_time():.2f} s in {time.monotonic() - t_wall0:.0f} s wall "
              f"(real-time factor {diag.get('real_time_factor', '?')}), lockstep timeouts "
              f"{diag.get('lockstep_timeouts', '?')}, watchdog trips {diag.get('watchdog_trips', '?')}")
        print(f"  upright: {'yes' if up else 'NO'}, estimate valid: {'yes' if est_ok else 'NO'}, controller: {ctrl}, "
              f"walked {dist:.3f} m in {fp.step_count if fp else 0} steps (commanded "
              f"{args.vx * args.walk if walk else 0:.2f} m)")
        if rs is not None and gt is not None:
            print(f"  estimated base (x, z) = ({rs.base_pose.position.x:.3f}, {rs.base_pose.position.z:.3f}) m vs "
                  f"true ({gt.pose.pose.position.x:.3f}, {gt.pose.pose.position.z:.3f}) m")
        code = code or (0 if up and est_ok and walked else 1)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        codes = launcher.shutdown()
        print(f"bruce demo: stopped {codes}")
    return code


def cmd_scenario(args) -> int:
    from . import scenario as scn

    sc = scn.Scenario(duration=args.duration, commands=scn.parse_cmd(args.cmd),
                      pushes=[scn.parse_push(p) for p in args.push], walk_at=None if args.stand_only else args.walk_at,
                      stand_at=args.stand_at, damp_at=args.damp_at, terrain=args.terrain,
                      terrain_height=args.terrain_height, slope_deg=args.slope, friction=args.friction,
                      mass_scale=args.mass_scale, sensor_noise=args.sensor_noise == "on", solver=args.solver,
                      seed=args.seed, sim_model_file=args.sim_model or "", model_file=args.model or "")
    mode = "inproc" if args.inproc else "graph"
    print(f"bruce scenario ({mode}): {args.duration:.1f} s, cmd {args.cmd}, {len(sc.pushes)} push(es), terrain "
          f"{sc.terrain}, mass scale {sc.mass_scale}, noise {args.sensor_noise}, solver {sc.solver}", flush=True)
    m = scn.run(sc, args.out, mode=mode, params_dir=args.params, title=args.title or f"bruce scenario ({mode})")
    v = m["mean_velocity"]
    print(f"bruce scenario: {'FELL' if m['fell'] else 'upright'}, {m['steps']} steps, distance "
          f"({m['distance_m'][0]:.3f}, {m['distance_m'][1]:.3f}) m, mean velocity "
          f"{'-' if v is None else '(%.3f, %.3f, %.3f)' % tuple(v)}, velocity error "
          f"{m['vel_error_mps'] if m['vel_error_mps'] is None else round(m['vel_error_mps'], 3)} m/s, max tilt "
          f"{m['max_tilt_deg']:.1f} deg, {m['wall_s']:.0f} s wall -> {args.out}/metrics.json", flush=True)
    return 1 if m["fell"] else 0


def cmd_launch(args) -> int:
    if args.params is not None and not Path(args.params).is_dir():
        print(f"bruce launch: --params {args.params}: no such directory", file=sys.stderr)
        return 2
    specs = _graph_specs(args, lockstep=args.lockstep, profile=args.profile)
    print(f"bruce launch {args.profile}: " + ", ".join(s.name for s in reversed(specs)), flush=True)
    launcher = Launcher(specs, log_dir=args.log_dir)
    launcher.start()
    code = 0
    try:
        dead = launcher.wait(timeout=args.duration)
        if dead:
            print(f"bruce launch: node(s) {dead} exited; stopping everything safely", file=sys.stderr)
            code = 1
    except KeyboardInterrupt:
        pass
    finally:
        print(f"bruce launch: stopped {launcher.shutdown()}")
    return code


# bruce bench WHAT: the module of each benchmark and how it is called with the command line's options
BENCHES = {
    "sim": ("bench_sim", lambda m, a, out: m.run(out, sim_seconds=a.seconds, lockstep_seconds=a.seconds,
                                                 params_dir=a.params)),
    "estimator": ("bench_estimator", lambda m, a, out: m.run(out, seconds=a.seconds, params_dir=a.params)),
    "planner": ("bench_planner", lambda m, a, out: m.run(out, seconds=min(a.seconds, 10.0), params_dir=a.params)),
    "wbc": ("bench_wbc", lambda m, a, out: m.run(out, seconds=min(a.seconds, 6.0), params_dir=a.params)),
    "ros": ("bench_ros", lambda m, a, out: m.run(out, seconds=min(a.seconds, 10.0))),
    "perf": ("bench_perf", lambda m, a, out: m.run(out, seconds=min(a.seconds, 600.0), params_dir=a.params,
                                                   rates=a.rates)),
    "robustness": ("bench_robustness", lambda m, a, out: m.run(out, directions=a.directions, iters=a.iters,
                                                               phases=tuple(float(x) for x in a.phases.split(",")),
                                                               workers=a.workers, address=a.address,
                                                               parts=tuple(a.parts.split(",")))),
    "bus": ("bench_bus", lambda m, a, out: m.run(out, seconds=min(a.seconds, 60.0), params_dir=a.params)),
    "fakehw": ("bench_fakehw", lambda m, a, out: m.run(out, params_dir=a.params)),
}


def cmd_bench(args) -> int:
    import importlib

    module, call = BENCHES[args.what]
    t0 = time.time()
    call(importlib.import_module(f"bruce_experiments.{module}"), args, Path(args.out))
    _write_bench_meta(Path(args.out), args.what, t0)
    return 0


def _write_bench_meta(out: Path, what: str, t0: float) -> None:
    """DIR/meta.json beside a bench's JSON: what was measured where (the machine, the commit, the command),
    so docs/benchmarks.md (scripts/gen_benchmarks_md.py) names the source of every figure."""
    import json
    import platform
    import subprocess

    def git(*a):
        try:
            return subprocess.run(["git", *a], capture_output=True, text=True, timeout=10,
                                  cwd=Path(__file__).resolve().parent).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() else ""
    meta = {"bench": what, "command": " ".join(["bruce", *sys.argv[1:]]),
            "started": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(t0)) + " UTC",
            "wall_s": round(time.time() - t0, 1), "commit": git("rev-parse", "--short", "HEAD"),
            "dirty": bool(git("status", "--porcelain", "--untracked-files=no")),
            "cpu": cpu, "cpus": os.cpu_count(), "python": platform.python_version()}
    out.mkdir(parents=True, exist_ok=True)
    (out / "meta.json").write_text(json.dumps(meta, indent=2))


def _forward(target: str):
    """A sub-command implemented by a module's own argparse main (its options after the name)."""
    def run(args) -> int:
        import importlib

        module, func = target.split(":")
        full = module if "." in module else f"bruce_experiments.{module}"
        return getattr(importlib.import_module(full), func)(args.rest)
    return run


def cmd_sysid(args) -> int:
    from bruce_sysid import pipeline

    from . import sysid_demo

    if args.action == "run":
        r = sysid_demo.run(args.out, duration=args.duration, period=args.period, iters=args.iters, seed=args.seed,
                         lam=args.lam, noise=not args.no_noise, walk=args.walk,
                         floating_duration=0.0 if args.hung_only else args.floating_duration,
                         torso_scale=args.torso_scale)
        return 0 if r["physically_consistent"] else 1
    if args.bag is None:
        print("bruce sysid fit: --bag is required", file=sys.stderr)
        return 2
    pipeline.fit(args.bag, args.out, lam=args.lam)
    return 0


def cmd_calibrate(args) -> int:
    from . import calibrate

    calibrate.run(args.out, workers=args.workers, address=args.address)
    return 0


def _sweep_options(p) -> None:
    """Where a sweep's cells run (bruce_experiments.sweep): N local workers, or a running Dask cluster."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, help="local sweep workers (default: the usable cores)")
    g.add_argument("--address", default=None, help="a Dask scheduler (tcp://host:8786) to run the cells on")


def cmd_plot(args) -> int:
    from .bagplot import plot_bag

    s = plot_bag(args.bag, args.out)
    print(f"bruce plot: {len(s.t)} samples, {len(s.touchdowns)} touchdowns -> {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bruce", description="BRUCE walking stack")
    parser.add_argument("--params", type=Path, default=None, help="parameters directory (default: params/)")
    parser.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID for the graph")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="the main job on the MuJoCo robot")
    demo.add_argument("--stand", type=float, default=1.0, help="simulated seconds standing before and after")
    demo.add_argument("--walk", type=float, default=4.0, help="simulated seconds of walking")
    demo.add_argument("--vx", type=float, default=0.2, help="forward speed command [m/s]")
    demo.add_argument("--wall-timeout", type=float, default=600.0, help="give up after this many wall seconds")
    demo.add_argument("--realtime", action="store_true",
                      help="pace the sim to the wall clock (default: lockstep, load-independent)")
    demo.add_argument("--viewer", action="store_true")
    demo.add_argument("--hold", action="store_true", help="joint-PD stand hold instead of the WBC")
    demo.add_argument("--verbose", action="store_true", help="show the nodes' logs")
    demo.add_argument("--log-dir", type=Path, default=Path("runs/demo"))
    demo.add_argument("--simple", action="store_true", help="the short stand/walk/stand demo instead of the tour")
    demo.add_argument("--out", type=Path, default=Path("runs/demo"), help="tour: metrics, plot, bag, video")
    demo.add_argument("--no-video", action="store_true", help="tour: skip the GIF")
    demo.set_defaults(func=cmd_demo)

    sc = sub.add_parser("scenario", help="one scenario -> DIR/metrics.json and DIR/fig4.png")
    mode = sc.add_mutually_exclusive_group()
    mode.add_argument("--graph", action="store_true", help="every node its own process over DDS (default)")
    mode.add_argument("--inproc", action="store_true", help="all cores in this process, lockstep, no DDS")
    sc.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
    sc.add_argument("--cmd", default="0,0,0", help="VX,VY,WZ (or VX VY WZ) or a file of 't vx vy wz' lines")
    sc.add_argument("--push", action="append", default=[], metavar="FX,FY,T0,DUR",
                    help="world-frame force on the torso [N] from T0 for DUR s (repeatable; -12,0,8,0.1 works)")
    sc.add_argument("--walk-at", type=float, default=1.0, help="request WALKING at this sim time [s]")
    sc.add_argument("--stand-only", action="store_true", help="never walk")
    sc.add_argument("--stand-at", type=float, default=None, help="request STANDING at this sim time [s]")
    sc.add_argument("--damp-at", type=float, default=None, help="request DAMPING at this sim time [s]")
    sc.add_argument("--terrain", default="flat", choices=["flat", "slats", "slope", "soft", "sliding"])
    sc.add_argument("--terrain-height", type=float, default=0.01, help="slat height [m]")
    sc.add_argument("--slope", type=float, default=5.0, help="slope [deg]")
    sc.add_argument("--friction", type=float, default=1.0)
    sc.add_argument("--mass-scale", type=float, default=1.0, help="scales the simulated robot's masses")
    sc.add_argument("--sensor-noise", choices=["on", "off"], default="off")
    sc.add_argument("--solver", choices=["daqp", "osqp"], default="daqp")
    sc.add_argument("--seed", type=int, default=0)
    sc.add_argument("--sim-model", default=None, help="MJCF of the simulated (true) robot, e.g. bruce sysid's")
    sc.add_argument("--model", default=None, help="MJCF of the controllers' model, e.g. the identified one")
    sc.add_argument("--title", default="")
    sc.add_argument("--out", type=Path, required=True)
    sc.set_defaults(func=cmd_scenario)

    launch = sub.add_parser("launch", help="start the graph")
    launch.add_argument("profile", choices=["sim", "hw", "fake-hw"],
                        help="sim: MuJoCo node; hw: BEAR driver + sensing board; fake-hw: those on the fake robot")
    launch.add_argument("--lockstep", action="store_true", help="sim: lockstep instead of real time")
    launch.add_argument("--realtime", dest="lockstep", action="store_false", help="sim: real time (default)")
    launch.add_argument("--record", type=Path, default=None, help="record every topic to this MCAP bag directory")
    launch.add_argument("--namespace", default=None, help="push every node into this namespace")
    launch.add_argument("--remap", action="append", default=[], metavar="FROM:=TO", help="remap on every node")
    launch.add_argument("--fake-dir", type=Path, default=None, help="fake-hw: where the fake robot links its ports")
    launch.add_argument("--duration", type=float, default=None, help="stop after this many wall seconds")
    launch.add_argument("--params", type=Path, default=argparse.SUPPRESS,
                        help="parameters directory (as the global --params)")
    launch.add_argument("--viewer", action="store_true")
    launch.add_argument("--hold", action="store_true", help="joint-PD stand hold instead of the WBC")
    launch.add_argument("--foxglove", action="store_true",
                        help="also start bruce-foxglove: the graph's topics on a Foxglove WebSocket")
    launch.add_argument("--foxglove-port", type=int, default=8765, help="the Foxglove bridge's port (default 8765)")
    launch.add_argument("--foxglove-host", default="127.0.0.1",
                        help="the Foxglove bridge's bind address (default 127.0.0.1; 0.0.0.0 opens it to the network)")
    launch.add_argument("--no-compose", action="store_true",
                        help="estimator and WBC as separate processes (default: one process, bruce-control)")
    launch.add_argument("--log-dir", type=Path, default=None)
    launch.set_defaults(func=cmd_launch)

    for name, module, help_ in (("record", "bruce_tools.recorder:record_main",
                                 "record topics into an MCAP bag (rosbag2 layout)"),
                                ("play", "bruce_tools.recorder:play_main", "replay a bag at its recorded timing"),
                                ("bag", "bruce_tools.recorder:bag_main",
                                 "bag tools: bruce bag reindex BAG (a killed recording)"),
                                ("chaos", "chaos:main", "faults and bad input injected into the graph: a table"),
                                ("sweep", "sweep:sweep_main", "in-process scenarios from a YAML grid on a task engine"),
                                ("teleop", "bruce_tools.teleop:main", "keyboard teleoperation on /cmd_vel"),
                                ("status", "bruce_tools.status:main", "one-screen live view of the graph")):
        sp = sub.add_parser(name, help=help_, add_help=False)
        sp.add_argument("rest", nargs=argparse.REMAINDER)
        sp.set_defaults(func=_forward(module))
    sy = sub.add_parser("sysid", help="identify the robot's mass-inertial parameters (paper eq. 1)")
    sy.add_argument("action", choices=["run", "fit"], help="run: excitation + hung sim + floating-base walk + "
                    "identify; fit: from a bag of the hung robot")
    sy.add_argument("--out", type=Path, required=True)
    sy.add_argument("--bag", type=Path, default=None, help="fit: bag of the hung robot (/joint_states)")
    sy.add_argument("--duration", type=float, default=30.0, help="run: excitation recording length [s]")
    sy.add_argument("--period", type=float, default=4.0, help="run: Fourier period [s]")
    sy.add_argument("--iters", type=int, default=25, help="run: excitation optimiser iterations")
    sy.add_argument("--lam", type=float, default=1e-4, help="weight of the log-det regulariser")
    sy.add_argument("--seed", type=int, default=0)
    sy.add_argument("--no-noise", action="store_true")
    sy.add_argument("--walk", action="store_true", help="run: also walk the true robot with both models")
    sy.add_argument("--floating-duration", type=float, default=30.0,
                    help="run: length of the floating-base (walking) recording [s]")
    sy.add_argument("--hung-only", action="store_true", help="run: no floating-base stage (the torso stays nominal)")
    sy.add_argument("--torso-scale", type=float, default=1.2, help="run: the true robot's torso mass/inertia scale")
    sy.set_defaults(func=cmd_sysid)

    cal = sub.add_parser("calibrate", help="measure the planner's velocity calibration (in-process)")
    cal.add_argument("--out", type=Path, default=None)
    _sweep_options(cal)
    cal.set_defaults(func=cmd_calibrate)

    plot = sub.add_parser("plot", help="the Fig. 4-style plot from a bag")
    plot.add_argument("bag", type=Path)
    plot.add_argument("--out", type=Path, required=True)
    plot.set_defaults(func=cmd_plot)

    bench = sub.add_parser("bench", help="benchmarks with JSON output")
    bench.add_argument("what", choices=list(BENCHES))
    bench.add_argument("--rates", default="500,1000", help="perf: control rates to run the graph at [Hz]")
    bench.add_argument("--directions", type=int, default=8, help="robustness: push directions")
    bench.add_argument("--phases", default="0.0,0.2,0.4,0.6,0.8", help="robustness: gait phases (fractions of T_nom)")
    bench.add_argument("--iters", type=int, default=5, help="robustness: bisection iterations")
    bench.add_argument("--parts", default="pushes,slats,speeds,mass", help="robustness: which parts to run")
    _sweep_options(bench)
    bench.add_argument("--out", type=Path, required=True)
    bench.add_argument("--seconds", type=float, default=20.0)
    bench.set_defaults(func=cmd_bench)
    return parser


FORWARDED = {"record": "bruce_tools.recorder:record_main", "play": "bruce_tools.recorder:play_main",
             "bag": "bruce_tools.recorder:bag_main", "chaos": "chaos:main", "sweep": "sweep:sweep_main",
             "teleop": "bruce_tools.teleop:main", "status": "bruce_tools.status:main"}


NUMERIC_LISTS = {"--cmd": 3, "--push": 4}  # options whose value is a list of numbers (may start with a minus)


def _numeric(token: str) -> bool:
    try:
        float(token)
        return True
    except ValueError:
        return False


def join_numeric_options(argv: list) -> list:
    """Negative numbers as users type them: ``--cmd -0.2,0.1,0`` or ``--cmd -0.2 0.1 0`` (argparse would read a
    leading minus as an option) become ``--cmd=-0.2,0.1,0``; ``--cmd=...`` and files pass unchanged."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        n = NUMERIC_LISTS.get(a)
        if n is not None and i + 1 < len(argv):
            nxt = argv[i + 1]
            parts = nxt.split(",")
            if len(parts) == n and all(_numeric(x) for x in parts):
                out.append(f"{a}={nxt}")
                i += 2
                continue
            group = argv[i + 1:i + 1 + n]
            if len(group) == n and all(_numeric(x) for x in group):
                out.append(f"{a}={','.join(group)}")
                i += 1 + n
                continue
        out.append(a)
        i += 1
    return out


def main(argv=None) -> int:
    argv = join_numeric_options(list(sys.argv[1:] if argv is None else argv))
    # record/play/teleop/status own their options: hand them everything after their name
    i = 0
    while i < len(argv) and argv[i].startswith("-"):
        i += 1 if "=" in argv[i] or argv[i] in ("-h", "--help") else 2
    if i < len(argv) and argv[i] == "bear":  # bruce bear check ...: the read-only BEAR bus check
        if argv[i + 1:i + 2] != ["check"]:
            print("usage: bruce bear check --port PORT [--baud B] [--ids ...] (read-only: nothing is written)",
                  file=sys.stderr)
            return 2
        from bruce_bear_driver import check

        apply_ros_env_defaults()
        return check.main(argv[i + 2:])
    if i < len(argv) and argv[i] in FORWARDED:
        args = build_parser().parse_args(argv[:i] + [argv[i]])
        args.rest = argv[i + 1:]
        apply_ros_env_defaults()
        if args.domain_id is not None:
            os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
        return _forward(FORWARDED[argv[i]])(args)
    args = build_parser().parse_args(argv)
    apply_ros_env_defaults()
    if args.domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
