"""`bruce status`: a one-screen live view of the graph: nodes alive, stream rates, controller
mode and QP timing, planner state, watchdogs and driver diagnostics (from /diagnostics)."""

from __future__ import annotations

import argparse
import time

from bruce_common.rosenv import apply_ros_env_defaults
from bruce_wbc import modes

from .monitor import TopicMonitor

EXPECTED_NODES = ("bruce_sim", "bruce_bear_driver", "bruce_sensor_board", "bruce_estimator", "bruce_planner",
                  "bruce_wbc")
MODE_NAMES = modes.NAMES


def screen(node, mon: TopicMonitor) -> str:
    names = set(node.get_node_names())
    lines = ["nodes: " + "  ".join(f"{n} {'up' if n in names else '--'}" for n in EXPECTED_NODES)]
    cs = mon.last.get("/controller_status")
    if cs is not None:
        lines.append(f"controller: {MODE_NAMES.get(cs.mode, cs.mode)} ({cs.reason}); "
                     f"tick p50 {cs.tick_time_us:.0f} us, p99 {cs.tick_time_us_p99:.0f} us; "
                     f"QP {cs.qp_solve_time_us:.0f} us, status {cs.qp_status}, "
                     f"failures {cs.qp_failures}, deadline misses {cs.deadline_misses}")
    ps = mon.last.get("/planner/status")
    if ps is not None:
        lines.append(f"planner: {MODE_NAMES.get(ps.mode, ps.mode)} ({ps.reason}); QP {ps.qp_solve_time_us:.0f} us, "
                     f"failures {ps.qp_failures}")
    lines.append("")
    lines += mon.summary_lines()
    lines.append("")
    for name, st in sorted(mon.diagnostics.items()):
        level = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}.get(int.from_bytes(st.level, "little")
                                                                if isinstance(st.level, bytes) else st.level, "?")
        lines.append(f"[{level:5s}] {name}: {st.message}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bruce status", description=__doc__.splitlines()[0])
    ap.add_argument("--once", type=float, default=None, metavar="S", help="listen S seconds, print once, exit")
    args = ap.parse_args(argv)
    apply_ros_env_defaults()
    from bruce_common import ros_runtime

    stop = ros_runtime.init([])
    import rclpy
    from rclpy.node import Node

    node = Node("bruce_status")
    mon = TopicMonitor(node)
    mon.add("/planner/status", ("bruce_msgs.msg", "ControllerStatus"))
    mon.add("/footstep_plan", ("bruce_msgs.msg", "FootstepPlan"))
    t0 = time.monotonic()
    next_draw = t0 + 1.0
    try:
        while not stop.is_set():
            rclpy.spin_once(node, timeout_sec=0.05)
            now = time.monotonic()
            if args.once is not None and now - t0 >= args.once:
                mon.update_rates()
                print(screen(node, mon), flush=True)
                break
            if args.once is None and now >= next_draw:
                next_draw = now + 1.0
                mon.update_rates()
                print("\033[2J\033[H" + screen(node, mon), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
