"""The `bruce` command line.

  bruce demo              the main job: the graph on the MuJoCo robot, with a live summary
  bruce launch sim        start the graph (sim, estimator, controller) until Ctrl-C
  bruce bench sim         sim benchmarks -> DIR/sim.json
  bruce bench estimator   estimator benchmarks -> DIR/estimator.json
  bruce bench planner     planner benchmarks and the LIPM push table -> DIR/planner.json
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from bruce_description.rosenv import apply_ros_env_defaults

from .launcher import Launcher, node_spec


def _graph_specs(args, lockstep: bool) -> list:
    """Controllers first (they are stopped first), the robot (sim) last."""
    sim_args = ["-p", f"time_mode:={'lockstep' if lockstep else 'realtime'}"]
    if getattr(args, "viewer", False):
        sim_args += ["-p", "viewer:=true"]
    controller = (node_spec("hold", "bruce_bringup.hold_node", args.params, use_sim_time=True)
                  if getattr(args, "hold", False) else
                  node_spec("wbc", "bruce_wbc.node", args.params, use_sim_time=True))
    return [controller,
            node_spec("estimator", "bruce_estimator.node", args.params, use_sim_time=True),
            node_spec("sim", "bruce_sim.node", args.params, ros_args=sim_args)]


def cmd_demo(args) -> int:
    import rclpy
    from rclpy.node import Node

    from .monitor import TopicMonitor

    what = "a joint-PD stand hold" if args.hold else "the whole-body controller standing"
    print("bruce demo: bringing up the MuJoCo robot (sim node, "
          f"{'real-time' if args.realtime else 'lockstep'}), the state estimator and {what}; "
          f"{args.duration:.0f} s, then a clean shutdown.", flush=True)
    launcher = Launcher(_graph_specs(args, lockstep=not args.realtime), log_dir=args.log_dir,
                        quiet=not args.verbose)
    launcher.start()
    rclpy.init()
    node = Node("bruce_demo_monitor")
    mon = TopicMonitor(node)
    code = 0
    try:
        t0 = time.monotonic()
        next_print = t0 + 1.0
        while time.monotonic() - t0 < args.duration:
            rclpy.spin_once(node, timeout_sec=0.02)
            if time.monotonic() >= next_print:
                next_print += 1.0
                mon.update_rates()
                print(f"--- t = {time.monotonic() - t0:4.1f} s (wall) ---")
                print("\n".join(mon.summary_lines()), flush=True)
            dead = launcher.dead()
            if dead:
                print(f"bruce demo: node(s) {dead} exited; stopping everything", file=sys.stderr)
                code = 1
                break
        gt = mon.last.get("/sim/ground_truth")
        diag = mon.diagnostics_values()
        ok = gt is not None and gt.pose.pose.position.z > 0.3 and mon.counts["/joint_states"] > 0
        rs = mon.last.get("/robot_state")
        est_ok = rs is not None and rs.valid
        cs = mon.last.get("/controller_status")
        ctrl_ok = args.hold or (cs is not None and cs.mode == 1)
        print("bruce demo summary: "
              f"{mon.counts['/joint_states']} joint states, sim time {diag.get('sim_time', '?')} s, "
              f"real-time factor {diag.get('real_time_factor', '?')}, "
              f"lockstep timeouts {diag.get('lockstep_timeouts', '?')}, "
              f"watchdog trips {diag.get('watchdog_trips', '?')}, "
              f"base height {gt.pose.pose.position.z if gt else float('nan'):.3f} m, "
              f"standing: {'yes' if ok else 'NO'}, estimate valid: {'yes' if est_ok else 'NO'}, "
              f"controller: {'hold' if args.hold else (cs.reason if cs else 'NO STATUS')}")
        if rs is not None and gt is not None:
            print(f"  estimated base height {rs.base_pose.position.z:.3f} m vs true "
                  f"{gt.pose.pose.position.z:.3f} m; CoM height {rs.dcm.z:.3f} m, omega {rs.omega:.2f} 1/s")
        code = code or (0 if ok and est_ok and ctrl_ok else 1)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        codes = launcher.shutdown()
        print(f"bruce demo: stopped {codes}")
    return code


def cmd_launch(args) -> int:
    launcher = Launcher(_graph_specs(args, lockstep=args.lockstep), log_dir=args.log_dir)
    launcher.start()
    try:
        dead = launcher.wait()
        if dead:
            print(f"bruce launch: node(s) {dead} exited; stopping everything safely", file=sys.stderr)
    except KeyboardInterrupt:
        pass
    finally:
        print(f"bruce launch: stopped {launcher.shutdown()}")
    return 0


def cmd_bench(args) -> int:
    if args.what == "sim":
        from . import bench_sim

        bench_sim.run(Path(args.out), sim_seconds=args.seconds, lockstep_seconds=args.seconds,
                      params_dir=args.params)
        return 0
    if args.what == "planner":
        from . import bench_planner

        bench_planner.run(Path(args.out), seconds=min(args.seconds, 10.0), params_dir=args.params)
        return 0
    if args.what == "estimator":
        from . import bench_estimator

        bench_estimator.run(Path(args.out), seconds=args.seconds, params_dir=args.params)
        return 0
    print(f"bruce bench: unknown benchmark {args.what!r}", file=sys.stderr)
    return 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bruce", description="BRUCE walking stack")
    parser.add_argument("--params", type=Path, default=None, help="parameters directory (default: params/)")
    parser.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID for the graph")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="the main job on the MuJoCo robot")
    demo.add_argument("--duration", type=float, default=10.0, help="wall seconds")
    demo.add_argument("--realtime", action="store_true",
                      help="pace the sim to the wall clock (default: lockstep, load-independent)")
    demo.add_argument("--viewer", action="store_true")
    demo.add_argument("--hold", action="store_true", help="joint-PD stand hold instead of the WBC")
    demo.add_argument("--verbose", action="store_true", help="show the nodes' logs")
    demo.add_argument("--log-dir", type=Path, default=Path("runs/demo"))
    demo.set_defaults(func=cmd_demo)

    launch = sub.add_parser("launch", help="start the graph")
    launch.add_argument("profile", choices=["sim"])
    launch.add_argument("--lockstep", action="store_true")
    launch.add_argument("--viewer", action="store_true")
    launch.add_argument("--hold", action="store_true", help="joint-PD stand hold instead of the WBC")
    launch.add_argument("--log-dir", type=Path, default=None)
    launch.set_defaults(func=cmd_launch)

    bench = sub.add_parser("bench", help="benchmarks with JSON output")
    bench.add_argument("what", choices=["sim", "estimator", "planner"])
    bench.add_argument("--out", type=Path, required=True)
    bench.add_argument("--seconds", type=float, default=20.0)
    bench.set_defaults(func=cmd_bench)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    apply_ros_env_defaults()
    if args.domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
