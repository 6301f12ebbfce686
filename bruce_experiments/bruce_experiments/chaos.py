"""`bruce chaos`: faults and bad input injected into the running graph, and what the robot did.

Each injection starts a fresh graph (the MuJoCo robot, lockstep unless said otherwise, so the outcome does not
depend on the machine's load), brings the robot to the state the injection needs, injects, and observes the
reaction on the graph's own topics (/controller_status, /diagnostics, /sim/ground_truth). The table: the
injection, the expected reaction, the observed one, the time to the safe state (the robot's time) and the data
lost. `bruce chaos --out DIR` writes DIR/chaos.json and DIR/chaos.md; the tests run the same injections.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from bruce_wbc import modes

FALL_HEIGHT = 0.2  # [m]
UPRIGHT_TILT_DEG = 30.0


@dataclass
class Outcome:
    injection: str
    expected: str
    observed: str = ""
    ok: bool = False
    time_to_safe_s: float | None = None  # the robot's time from the injection to the safe state
    data_lost: str = "none"
    details: dict = field(default_factory=dict)


class Graph:
    """A launched graph with a probe node: modes, diagnostics, ground truth, the sim's time."""

    def __init__(self, lockstep: bool = True, compose: bool = True, log_dir: Path | None = None, **opts):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.node import Node

        from bruce_bringup.graph import GraphOptions, graph_specs
        from bruce_bringup.launcher import Launcher
        from bruce_common.ros_runtime import reliable_qos
        from bruce_msgs.msg import ControllerStatus

        o = GraphOptions(lockstep=lockstep, compose=compose, **opts)
        if hasattr(o, "state_publisher"):
            o.state_publisher = False  # not what is under test: keep the machine for the control loop
        self.launcher = Launcher(graph_specs(o), log_dir=log_dir, quiet=True)
        self.launcher.start()
        rclpy.init()
        self.rclpy = rclpy
        self.node = Node("bruce_chaos")
        self.status, self.diag, self.truth, self.modes = None, {}, {}, []
        self.max_tilt = 0.0
        self.killed: set = set()  # nodes this injection killed on purpose

        def on_status(m):
            if self.status is None or m.mode != self.status.mode:
                self.modes.append((self.sim_time(), int(m.mode), m.reason))
            self.status = m

        def on_diag(arr):
            for st in arr.status:
                self.diag[st.name] = {kv.key: kv.value for kv in st.values} | {"_message": st.message}

        def on_truth(m):
            q = m.pose.pose.orientation
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (q.x * q.x + q.y * q.y)))))
            self.truth = {"t": m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, "z": m.pose.pose.position.z,
                          "tilt": tilt, "x": m.pose.pose.position.x}
            self.max_tilt = max(self.max_tilt, tilt)

        self.node.create_subscription(ControllerStatus, "controller_status", on_status, reliable_qos(10))
        self.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, reliable_qos(50))
        self.node.create_subscription(Odometry, "sim/ground_truth", on_truth, reliable_qos())

    def sim_time(self) -> float:
        return self.truth.get("t", 0.0)

    def sim_diag(self) -> dict:
        return self.diag.get("bruce_sim: actuators", {})

    def spin(self, seconds: float = 0.01, until=None) -> bool:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            self.rclpy.spin_once(self.node, timeout_sec=0.01)
            dead = set(self.launcher.dead()) - self.killed
            if dead:
                raise RuntimeError(f"node(s) {sorted(dead)} exited")
            if until is not None and until():
                return True
        return until is None or until()

    def spin_sim(self, sim_seconds: float, wall_timeout: float = 120.0) -> bool:
        t_end = self.sim_time() + sim_seconds
        return self.spin(wall_timeout, lambda: self.sim_time() >= t_end)

    def mode(self) -> int | None:
        return None if self.status is None else int(self.status.mode)

    def upright(self) -> bool:
        return self.truth.get("z", 0.0) > FALL_HEIGHT and self.truth.get("tilt", 90.0) < UPRIGHT_TILT_DEG

    def standing(self, wall_timeout: float = 120.0) -> bool:
        return self.spin(wall_timeout, lambda: self.mode() == modes.STANDING and self.sim_time() > 0.5)

    def request(self, mode: int) -> None:
        from bruce_msgs.srv import SetMode

        client = self.node.create_client(SetMode, "controller/set_mode")
        if not self.spin(30.0, client.service_is_ready):
            raise RuntimeError("controller/set_mode is not available")
        fut = client.call_async(SetMode.Request(mode=mode))
        if not self.spin(10.0, fut.done) or not fut.result().success:
            raise RuntimeError(f"mode {mode} request refused: {fut.result().message if fut.done() else 'no answer'}")

    def pid(self, name: str) -> int:
        return self.launcher.procs[name].pid

    def kill(self, name: str, sig=signal.SIGKILL) -> None:
        self.killed.add(name)
        os.kill(self.pid(name), sig)

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()
        self.launcher.shutdown()


# --- injections ------------------------------------------------------------------------------------------
def future_stamped_command(log_dir=None) -> Outcome:
    out = Outcome("a /joint_commands stamped 1000 s ahead (lockstep)",
                  "rejected and counted; lockstep keeps waiting for each tick's command")
    from builtin_interfaces.msg import Time

    from bruce_common.ros_runtime import reliable_qos
    from bruce_description import model as desc
    from bruce_msgs.msg import JointCommand

    g = Graph(log_dir=log_dir)
    try:
        assert g.standing(), "never stood"
        pub = g.node.create_publisher(JointCommand, "joint_commands", reliable_qos())
        g.spin(3.0, lambda: pub.get_subscription_count() > 0)
        g.spin(1.5)  # a fresh diagnostics sample
        d0, w0, s0 = dict(g.sim_diag()), time.monotonic(), g.sim_time()
        n = desc.N_JOINTS
        cmd = JointCommand(mode=JointCommand.MODE_DIRECT_FORCE, name=list(desc.JOINT_NAMES), position=[0.0] * n,
                           velocity=[0.0] * n, effort=[0.0] * n, kp=[0.0] * n, kd=[0.0] * n)
        cmd.header.stamp = Time(sec=int(s0) + 1000, nanosec=0)
        pub.publish(cmd)
        g.spin(3.0)
        d1, w1, s1 = dict(g.sim_diag()), time.monotonic(), g.sim_time()
        future = int(d1.get("future_commands", 0)) - int(d0.get("future_commands", 0))
        rate = (s1 - s0) / (w1 - w0)
        out.details = {"future_commands_counted": future, "sim_per_wall_after": round(rate, 2),
                       "lockstep_timeouts": int(d1.get("lockstep_timeouts", 0)) - int(d0.get("lockstep_timeouts", 0))}
        out.ok = future == 1 and g.mode() == modes.STANDING and g.upright() and out.details["lockstep_timeouts"] == 0
        out.observed = (f"{future} rejected as from the future; the sim ran {rate:.2f}x on the controller's "
                        f"commands, still standing")
        out.time_to_safe_s = 0.0
    finally:
        g.close()
    return out


def paused_controller(pause_s: float = 1.0, log_dir=None) -> Outcome:
    out = Outcome(f"the control process stopped for {pause_s:.0f} s (SIGSTOP, lockstep)",
                  "nothing: the robot's time waits for it (no watchdog fires, no fault)")
    g = Graph(log_dir=log_dir)
    try:
        assert g.standing(), "never stood"
        g.spin_sim(0.5)
        g.spin(1.5)  # a fresh diagnostics sample
        d0 = dict(g.sim_diag())
        os.kill(g.pid("control"), signal.SIGSTOP)
        time.sleep(pause_s)  # the injection itself: a wall-clock pause of the controller
        os.kill(g.pid("control"), signal.SIGCONT)
        g.spin_sim(1.0)
        g.spin(1.5)
        d1 = dict(g.sim_diag())
        timeouts = int(d1.get("lockstep_timeouts", 0)) - int(d0.get("lockstep_timeouts", 0))
        trips = int(d1.get("watchdog_trips", 0)) - int(d0.get("watchdog_trips", 0))
        period = 1.0 / float(d1.get("control_rate_hz", 500))
        out.details = {"lockstep_timeouts": timeouts, "sim_time_moved_by_timeouts_s": timeouts * period,
                       "watchdog_trips": trips, "mode_after": g.mode()}
        out.ok = g.mode() == modes.STANDING and g.upright() and trips == 0 and timeouts * period < 0.02
        out.observed = (f"{timeouts} lockstep timeout(s): the robot's time moved {1e3 * timeouts * period:.0f} ms "
                        f"without it; {trips} watchdog trips; the controller "
                        f"{'stayed STANDING' if g.mode() == modes.STANDING else f'went to mode {g.mode()}'}")
        out.time_to_safe_s = 0.0
    finally:
        g.close()
    return out


_FLOOD = r"""
import math, sys, time
from bruce_common import ros_runtime
from bruce_description import model as desc
ros_runtime.init([])
import rclpy
from rclpy.node import Node
from bruce_msgs.msg import JointCommand
n = Node("chaos_flood")
pub = n.create_publisher(JointCommand, "joint_commands", ros_runtime.reliable_qos())
t_end = time.monotonic() + 10.0
while pub.get_subscription_count() == 0 and time.monotonic() < t_end:
    time.sleep(0.05)
k = desc.N_JOINTS
m = JointCommand(mode=JointCommand.MODE_DIRECT_FORCE, name=list(desc.JOINT_NAMES), position=[math.nan] * k,
                 velocity=[0.0] * k, effort=[0.0] * k, kp=[0.0] * k, kd=[0.0] * k)
sent, t_end = 0, time.monotonic() + float(sys.argv[1])
while time.monotonic() < t_end:
    pub.publish(m)
    sent += 1
print(sent, flush=True)
"""


def invalid_command_flood(seconds: float = 3.0, log_dir=None) -> Outcome:
    out = Outcome(f"NaN /joint_commands as fast as a Python publisher sends them, {seconds:.0f} s (lockstep)",
                  "every one seen is rejected and counted, cheaper than a valid one; the robot keeps standing")
    g = Graph(log_dir=log_dir)
    try:
        assert g.standing(), "never stood"
        g.spin(1.5)
        d0 = dict(g.sim_diag())
        proc = subprocess.Popen([sys.executable, "-c", _FLOOD, str(seconds)], stdout=subprocess.PIPE, text=True,
                                env=dict(os.environ))
        while proc.poll() is None:
            g.spin(0.1)
        sent = int(proc.stdout.read().strip() or 0)
        g.spin(2.5)
        d1 = dict(g.sim_diag())
        rejected = int(d1.get("rejected_commands", 0)) - int(d0.get("rejected_commands", 0))
        accepted = int(d1.get("accepted_commands", 0)) - int(d0.get("accepted_commands", 0))
        trips = int(d1.get("watchdog_trips", 0)) - int(d0.get("watchdog_trips", 0))
        out.details = {"sent": sent, "rate_hz": round(sent / seconds), "rejected_counted": rejected,
                       "valid_accepted": accepted, "watchdog_trips": trips,
                       "lockstep_timeouts": int(d1.get("lockstep_timeouts", 0)) - int(d0.get("lockstep_timeouts", 0))}
        out.ok = g.mode() == modes.STANDING and g.upright() and trips == 0
        out.observed = (f"{sent} sent ({sent / seconds:.0f}/s), {rejected} rejected and counted "
                        f"({100.0 * rejected / max(sent, 1):.0f} %), {accepted} valid commands through; "
                        f"{'still standing' if out.ok else 'the robot did not stay standing'}")
        if rejected < sent:
            out.data_lost = f"{sent - rejected} flood messages dropped by DDS before the node saw them"
    finally:
        g.close()
    return out


def extreme_cmd_vel(log_dir=None) -> Outcome:
    out = Outcome("/cmd_vel of 100 m/s while walking (lockstep)",
                  "clamped to the speed limit and reported on /diagnostics; the step-by-step filter ramps it")
    from geometry_msgs.msg import Twist

    from bruce_common.ros_runtime import reliable_qos

    g = Graph(log_dir=log_dir)
    try:
        assert g.standing(), "never stood"
        g.request(modes.WALKING)
        assert g.spin(20.0, lambda: g.mode() == modes.WALKING), f"never walked: {g.status.reason if g.status else '?'}"
        pub = g.node.create_publisher(Twist, "cmd_vel", reliable_qos(10))
        fast = Twist()
        fast.linear.x = 100.0
        t_end = g.sim_time() + 6.0
        while g.sim_time() < t_end and g.mode() == modes.WALKING:
            pub.publish(fast)
            g.spin(0.02)
        planner = g.diag.get("bruce_planner: planner", {})
        clamped = int(planner.get("cmd_vel_clamped", 0))
        out.details = {"cmd_vel_clamped": clamped, "cmd_target": planner.get("cmd_target"),
                       "max_tilt_deg": round(g.max_tilt, 1), "mode": g.mode()}
        out.ok = clamped > 0 and g.upright() and g.mode() == modes.WALKING
        out.observed = (f"clamped {clamped} times to ({planner.get('cmd_target')}); "
                        f"{'walking' if g.mode() == modes.WALKING else f'mode {g.mode()}'}, "
                        f"max tilt {g.max_tilt:.1f} deg")
    finally:
        g.close()
    return out


WALK_TRIES = 3  # planner_dies: walks requested at most, until one lasts until the kill


def planner_dies(log_dir=None) -> Outcome:
    out = Outcome("the planner process killed while walking (separate processes, lockstep)",
                  "the controller lands a capture step and stands on both feet; FAULT only if it cannot")
    g = Graph(compose=False, log_dir=log_dir)
    try:
        assert g.standing(), "never stood"
        from geometry_msgs.msg import Twist

        from bruce_common.ros_runtime import reliable_qos

        pub = g.node.create_publisher(Twist, "cmd_vel", reliable_qos(10))
        cmd = Twist()
        cmd.linear.x = 0.3
        # The precondition: walking when the planner dies. The planner's own process runs beside the lockstep, so
        # on a loaded machine its first plan can miss the controller's first_plan_timeout_s (the controller then
        # stands again, as it should: tests/test_controller.py); the walk is requested again, at most WALK_TRIES.
        fallbacks = []
        for _ in range(WALK_TRIES):
            g.request(modes.WALKING)
            assert g.spin(20.0, lambda: g.mode() == modes.WALKING), \
                f"never walked: {g.status.reason if g.status else '?'}"
            t_end = g.sim_time() + 2.5
            while g.sim_time() < t_end and g.mode() == modes.WALKING:
                pub.publish(cmd)
                g.spin(0.02)
            if g.mode() == modes.WALKING:
                break
            fallbacks.append(g.status.reason if g.status else "?")
            assert g.spin(20.0, lambda: g.mode() == modes.STANDING), "did not stand after the walk ended"
        assert g.mode() == modes.WALKING, f"no walk lasted 2.5 s: {fallbacks}"
        t_kill = g.sim_time()
        g.kill("planner")
        g.spin(60.0, lambda: g.mode() not in (modes.WALKING, None))
        t_safe = next((t for t, m, _r in g.modes if t >= t_kill and m != modes.WALKING), None)
        g.spin_sim(1.5)
        out.details = {"modes_after": [(round(t, 3), m, r) for t, m, r in g.modes if t >= t_kill],
                       "modes_before": [(round(t, 3), m, r) for t, m, r in g.modes if t < t_kill][-3:],
                       "t_kill": round(t_kill, 3), "max_tilt_deg": round(g.max_tilt, 1),
                       "walks_ended_before_the_kill": fallbacks}
        out.ok = g.mode() == modes.STANDING and g.upright()
        out.observed = (f"{'STANDING' if g.mode() == modes.STANDING else f'mode {g.mode()}'} "
                        f"({g.status.reason if g.status else '?'}), max tilt {g.max_tilt:.1f} deg")
        out.time_to_safe_s = None if t_safe is None else round(t_safe - t_kill, 3)
    finally:
        g.close()
    return out


def controller_dies(log_dir=None) -> Outcome:
    out = Outcome("the control process killed while standing (SIGKILL, real time)",
                  "the sim's command watchdog damps within command_timeout_s (20 ms) of the robot's time")
    g = Graph(lockstep=False, log_dir=log_dir)
    try:
        assert g.standing(), "never stood"
        g.spin_sim(0.5)
        t_kill = g.sim_time()
        g.kill("control")
        got = g.spin(10.0, lambda: g.sim_diag().get("_message") == "damping: command watchdog")
        t_seen = g.sim_time()
        out.details = {"damping_seen": got, "watchdog_trips": g.sim_diag().get("watchdog_trips")}
        out.ok = bool(got)
        out.observed = ("the sim reports 'damping: command watchdog'" if got else "no damping reported")
        out.time_to_safe_s = None  # the trip itself is at 20 ms of sim time (tests/test_sim_physics.py); the
        out.details["reported_after_s"] = round(t_seen - t_kill, 3)  # report comes with the 1 Hz diagnostics
    finally:
        g.close()
    return out


def bad_parameter() -> Outcome:
    out = Outcome("an unknown key in a parameter file (max_vxx in planner.yaml)",
                  "a one-line start-up error naming file and key; the node does not start")
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "planner.yaml"
        f.write_text("bruce_planner:\n  ros__parameters:\n    max_vxx: 0.3\n")
        res = subprocess.run([sys.executable, "-m", "bruce_planner.node", "--ros-args", "--params-file", str(f)],
                             capture_output=True, text=True, timeout=60)
    line = res.stderr.strip().splitlines()[-1] if res.stderr.strip() else ""
    out.ok = res.returncode == 2 and "max_vxx" in line and "Traceback" not in res.stderr
    out.observed = f"exit {res.returncode}: {line}"
    return out


INJECTIONS = {"future_stamped_command": future_stamped_command, "paused_controller": paused_controller,
              "invalid_command_flood": invalid_command_flood, "extreme_cmd_vel": extreme_cmd_vel,
              "planner_dies": planner_dies, "controller_dies": controller_dies, "bad_parameter": bad_parameter}


def run(out_dir: Path, only=None) -> list:
    from bruce_common.rosenv import apply_ros_env_defaults

    apply_ros_env_defaults()
    out_dir.mkdir(parents=True, exist_ok=True)
    names = only or list(INJECTIONS)
    results = []
    for i, name in enumerate(names, 1):
        print(f"[chaos {i}/{len(names)}] {name} ...", flush=True)
        fn = INJECTIONS[name]
        kwargs = {"log_dir": out_dir / "logs" / name} if "log_dir" in fn.__code__.co_varnames else {}
        try:
            r = fn(**kwargs)
        except Exception as exc:  # noqa: BLE001 - an injection that could not run is a result too
            r = Outcome(name, "", observed=f"could not run: {exc!r}")
        results.append(r)
        print(f"  {'ok  ' if r.ok else 'FAIL'} {r.observed}", flush=True)
    (out_dir / "chaos.json").write_text(json.dumps([asdict(r) for r in results], indent=2, default=str))
    lines = ["| injection | expected | observed | time to safe state | data lost |", "|---|---|---|---|---|"]
    for r in results:
        safe = "-" if r.time_to_safe_s is None else f"{r.time_to_safe_s:.3f} s"
        lines.append(f"| {r.injection} | {r.expected} | {'' if r.ok else '**FAILED** '}{r.observed} | {safe} | "
                     f"{r.data_lost} |")
    (out_dir / "chaos.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"bruce chaos: {sum(r.ok for r in results)}/{len(results)} as expected -> {out_dir / 'chaos.md'}")
    return results


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="bruce chaos", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/chaos"))
    ap.add_argument("--only", nargs="+", choices=list(INJECTIONS), default=None)
    a = ap.parse_args(argv)
    results = run(a.out, a.only)
    return 0 if all(r.ok for r in results) else 1
