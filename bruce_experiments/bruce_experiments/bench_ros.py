"""`bruce bench ros`: what a message costs here, per type, executor and QoS (the graph's budget).

For each case a publisher process sends the message at ``rate`` Hz to a receiver process (one
subscription); both measure their own CPU time (getrusage: the DDS threads included) over the window
and subtract their idle cost (the same process with the publisher or subscription absent), so
  receive_us  = CPU of the receiving process per received message
  publish_us  = CPU of the publishing process per published message (one subscriber matched)
Cases: the graph's message types (JointState, Imu, FootContacts, RobotState, JointCommand,
FootstepPlan) x executor (events = rclpy's EventsExecutor, single = SingleThreadedExecutor) x QoS
(reliable, best_effort). Writes DIR/ros.json and a one-line summary. Run alone: it is a CPU benchmark.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

TYPES = {"JointState": "sensor_msgs.msg", "Imu": "sensor_msgs.msg", "FootContacts": "bruce_msgs.msg",
         "RobotState": "bruce_msgs.msg", "JointCommand": "bruce_msgs.msg", "FootstepPlan": "bruce_msgs.msg"}
EXECUTORS = ("events", "single")
QOS = ("reliable", "best_effort")
WARMUP_S = 1.5
TOPIC = "bench_ros"


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _message(type_name: str):
    import importlib

    from bruce_description import model as desc

    cls = getattr(importlib.import_module(TYPES[type_name]), type_name)
    m = cls()
    n = desc.N_JOINTS
    if type_name == "JointState":
        m.name, m.position, m.velocity, m.effort = list(desc.JOINT_NAMES), [0.1] * n, [0.2] * n, [0.3] * n
    elif type_name == "JointCommand":
        m.name = list(desc.JOINT_NAMES)
        m.position = m.velocity = m.effort = m.kp = m.kd = [0.5] * n
    elif type_name == "RobotState":
        m.joint_name, m.q, m.dq = list(desc.JOINT_NAMES), [0.1] * n, [0.2] * n
    elif type_name == "FootstepPlan":
        from geometry_msgs.msg import Point, Vector3

        m.footholds = [Point(x=0.1, y=0.2, z=0.0)] * 3
        m.dcm_offsets = [Vector3(x=0.01, y=0.02, z=0.0)] * 3
    return cls, m


def _qos(kind: str):
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    rel = ReliabilityPolicy.RELIABLE if kind == "reliable" else ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=rel)


def _spin_for(executor, seconds: float) -> None:
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        executor.spin_once(timeout_sec=0.01)


def role_main(argv) -> int:
    """One side of a case, in its own process: prints a JSON line with its CPU figures."""
    ap = argparse.ArgumentParser()
    ap.add_argument("role", choices=["pub", "sub"])
    ap.add_argument("--type", required=True)
    ap.add_argument("--executor", required=True)
    ap.add_argument("--qos", required=True)
    ap.add_argument("--rate", type=float, required=True)
    ap.add_argument("--seconds", type=float, required=True)
    a = ap.parse_args(argv)
    from bruce_common import ros_runtime

    ros_runtime.init([])
    import rclpy
    from rclpy.node import Node

    node = Node(f"bench_ros_{a.role}")
    ex = ros_runtime.make_executor(a.executor)
    ex.add_node(node)
    cls, msg = _message(a.type)
    count = [0]
    out = {}
    if a.role == "sub":
        _spin_for(ex, 0.5)
        c0, t0 = _cpu_s(), time.monotonic()
        _spin_for(ex, a.seconds / 2)
        out["idle_cpu_per_s"] = (_cpu_s() - c0) / (time.monotonic() - t0)
        node.create_subscription(cls, TOPIC, lambda _m: count.__setitem__(0, count[0] + 1), _qos(a.qos))
        _spin_for(ex, WARMUP_S)
        n0, c0, t0 = count[0], _cpu_s(), time.monotonic()
        _spin_for(ex, a.seconds)
        dt = time.monotonic() - t0
        out.update(received=count[0] - n0, cpu_per_s=(_cpu_s() - c0) / dt, wall_s=dt)
    else:
        pub = node.create_publisher(cls, TOPIC, _qos(a.qos))
        from rclpy.clock import Clock, ClockType

        def send():
            pub.publish(msg)
            count[0] += 1

        t_end = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 and time.monotonic() < t_end:
            _spin_for(ex, 0.05)
        timer = node.create_timer(1.0 / a.rate, send, clock=Clock(clock_type=ClockType.STEADY_TIME))
        _spin_for(ex, WARMUP_S)
        n0, c0, t0 = count[0], _cpu_s(), time.monotonic()
        _spin_for(ex, a.seconds)
        dt = time.monotonic() - t0
        out.update(published=count[0] - n0, cpu_per_s=(_cpu_s() - c0) / dt, wall_s=dt)
        timer.cancel()
        # the same timer without publishing: the idle and timer cost to subtract
        count[0] = 0
        node.create_timer(1.0 / a.rate, lambda: count.__setitem__(0, count[0] + 1),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        _spin_for(ex, 0.5)
        n0, c0, t0 = count[0], _cpu_s(), time.monotonic()
        _spin_for(ex, a.seconds / 2)
        out["idle_cpu_per_s"] = (_cpu_s() - c0) / (time.monotonic() - t0)
        _spin_for(ex, WARMUP_S)  # the receiver is still measuring: keep the process up
    print(json.dumps(out), flush=True)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _case(type_name: str, executor: str, qos: str, rate: float, seconds: float) -> dict:
    args = ["--type", type_name, "--executor", executor, "--qos", qos, "--rate", str(rate), "--seconds",
            str(seconds)]
    cmd = [sys.executable, "-m", "bruce_experiments.bench_ros"]
    env = dict(os.environ)
    sub = subprocess.Popen(cmd + ["sub"] + args, stdout=subprocess.PIPE, text=True, env=env)
    time.sleep(0.2 + seconds / 2)  # the receiver measures its idle cost first
    pub = subprocess.Popen(cmd + ["pub"] + args, stdout=subprocess.PIPE, text=True, env=env)
    s_out, _ = sub.communicate(timeout=120)
    p_out, _ = pub.communicate(timeout=120)
    s, p = json.loads(s_out.strip().splitlines()[-1]), json.loads(p_out.strip().splitlines()[-1])
    rx = s["received"] / s["wall_s"]
    tx = p["published"] / p["wall_s"]
    return {"type": type_name, "executor": executor, "qos": qos, "rate_hz": rate,
            "received_per_s": round(rx, 1), "published_per_s": round(tx, 1),
            "receive_us": round(1e6 * (s["cpu_per_s"] - s["idle_cpu_per_s"]) / max(rx, 1e-9), 1),
            "publish_us": round(1e6 * (p["cpu_per_s"] - p["idle_cpu_per_s"]) / max(tx, 1e-9), 1),
            "receiver_cpu_percent": round(100 * s["cpu_per_s"], 1),
            "publisher_cpu_percent": round(100 * p["cpu_per_s"], 1)}


def run(out: Path, seconds: float = 4.0, rate: float = 1000.0, types=None, executors=EXECUTORS, qos=QOS) -> dict:
    from bruce_common.rosenv import apply_ros_env_defaults

    apply_ros_env_defaults()
    out.mkdir(parents=True, exist_ok=True)
    cases = [(t, e, q) for t in (types or list(TYPES)) for e in executors for q in qos]
    res = {"rate_hz": rate, "seconds": seconds, "cases": []}
    for i, (t, e, q) in enumerate(cases, 1):
        r = _case(t, e, q, rate, seconds)
        res["cases"].append(r)
        print(f"[bench ros {i}/{len(cases)}] {t:12s} {e:6s} {q:11s}: receive {r['receive_us']:6.1f} us, publish "
              f"{r['publish_us']:6.1f} us per message ({r['received_per_s']:.0f}/s received)", flush=True)
    (out / "ros.json").write_text(json.dumps(res, indent=2))
    ev = [c for c in res["cases"] if c["executor"] == "events" and c["qos"] == "reliable"]
    st = [c for c in res["cases"] if c["executor"] == "single" and c["qos"] == "reliable"]
    med = (lambda xs: sorted(xs)[len(xs) // 2] if xs else float("nan"))  # noqa: E731
    print(f"bench ros: receive per message (reliable, median over types) events "
          f"{med([c['receive_us'] for c in ev]):.0f} us, single {med([c['receive_us'] for c in st]):.0f} us; "
          "publish events "
          f"{med([c['publish_us'] for c in ev]):.0f} us -> {out / 'ros.json'}")
    return res


if __name__ == "__main__":
    raise SystemExit(role_main(sys.argv[1:]))
