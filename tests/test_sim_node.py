"""bruce_sim as a real process over DDS: topics, lockstep, watchdog, bad input, services."""

import math
import subprocess
import sys

import pytest

from .conftest import PARAMS, ROOT, control_period, spin_until

pytestmark = pytest.mark.ros

SIM = "bruce_sim.node"


class Probe:
    """Subscribes to the sim's outputs and can act as its controller."""

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState

        from bruce_common.ros_runtime import reliable_qos as _qos
        from bruce_msgs.msg import FootContacts, JointCommand

        self.node = node
        self.msgs = {"js": [], "imu": [], "contacts": [], "clock": [], "diag": []}
        node.create_subscription(JointState, "joint_states", self.msgs["js"].append, _qos())
        node.create_subscription(Imu, "imu", self.msgs["imu"].append, _qos())
        node.create_subscription(FootContacts, "foot_contacts", self.msgs["contacts"].append, _qos())
        node.create_subscription(Clock, "/clock", self.msgs["clock"].append, _qos(10))
        node.create_subscription(DiagnosticArray, "/diagnostics", self.msgs["diag"].append, _qos(10))
        self.pub = node.create_publisher(JointCommand, "joint_commands", _qos())
        self.JointCommand = JointCommand

    def hold_command(self, stamp, **over):
        from bruce_description import model as desc

        n = desc.N_JOINTS
        f = dict(mode=1, name=list(desc.JOINT_NAMES), position=desc.default_model().stand_joint_positions.tolist(),
                 velocity=[0.0] * n, effort=[0.0] * n, kp=[60.0] * n, kd=[1.0] * n)
        f.update(over)
        msg = self.JointCommand(**f)
        msg.header.stamp = stamp
        return msg

    def diag(self):
        if not self.msgs["diag"]:
            return {}, ""
        st = self.msgs["diag"][-1].status[0]
        return {kv.key: kv.value for kv in st.values}, st.message


def test_sim_process_publishes_its_topics_and_stops_cleanly(rclpy_node, node_process):
    sim = node_process(SIM, PARAMS / "sim.yaml", "-p", "wait_for_first_command:=false")
    probe = Probe(rclpy_node)
    ok = spin_until(rclpy_node, lambda: all(len(v) > 50 for k, v in probe.msgs.items() if k != "diag"), 30.0)
    assert ok, {k: len(v) for k, v in probe.msgs.items()}
    js = probe.msgs["js"][-1]
    assert len(js.name) == 10 and len(js.position) == 10 and all(math.isfinite(x) for x in js.position)
    imu = probe.msgs["imu"][-1]
    assert imu.orientation_covariance[0] == -1.0  # gyro + accelerometer only
    code, out = sim.stop()
    assert code == 0, out
    assert "Traceback" not in out


def test_lockstep_waits_for_each_command_rejects_bad_ones_and_damps_when_they_stop(rclpy_node, node_process):
    sim = node_process(SIM, PARAMS / "sim.yaml", "-p", "time_mode:=lockstep", "-p", "lockstep_timeout_s:=0.5",
                       "-p", "diagnostics_rate_hz:=20.0")
    probe = Probe(rclpy_node)
    answered = set()
    bad_sent = 0

    def control(send_bad: bool = True):
        nonlocal bad_sent
        for js in probe.msgs["js"]:
            t = js.header.stamp.sec + js.header.stamp.nanosec * 1e-9
            if t in answered:
                continue
            answered.add(t)
            if send_bad and len(answered) % 50 == 0:  # a bad command first: it must be rejected and change nothing
                bad = [probe.hold_command(js.header.stamp, position=[math.nan] * 10),
                       probe.hold_command(js.header.stamp, name=["a"] * 10),
                       probe.hold_command(js.header.stamp, kp=[1.0] * 3)][bad_sent % 3]
                probe.pub.publish(bad)
                bad_sent += 1
            probe.pub.publish(probe.hold_command(js.header.stamp))
        probe.msgs["js"].clear()
        return len(answered) >= 400

    assert spin_until(rclpy_node, control, 90.0), len(answered)
    # every rejected command is counted (the diagnostics may lag the last ones by a period); the ticks keep being
    # answered meanwhile: an unanswered tick is a lockstep timeout 0.5 s later (a loaded machine's diagnostics
    # came later than that, and the count read 1)
    assert spin_until(rclpy_node, lambda: control(send_bad=False)
                      and int(probe.diag()[0].get("rejected_commands", 0)) >= bad_sent, 10.0), (probe.diag(), bad_sent)
    values, message = probe.diag()
    assert int(values["accepted_commands"]) >= 300
    assert values["lockstep_timeouts"] == "0"  # every tick waited for its command
    assert int(values["rejected_commands"]) == bad_sent and bad_sent >= 6
    assert message == "direct force"
    stamps = sorted(answered)
    steps = [b - a for a, b in zip(stamps, stamps[1:])]
    dt = control_period()
    assert max(steps) == pytest.approx(dt, abs=1e-6) and min(steps) == pytest.approx(dt, abs=1e-6)
    # Commands stop: the sim advances on timeouts and its watchdog drops it into damping.
    assert spin_until(rclpy_node, lambda: probe.diag()[1] == "damping: command watchdog", 30.0), probe.diag()
    values, _ = probe.diag()
    assert int(values["lockstep_timeouts"]) > 0 and int(values["watchdog_trips"]) >= 1
    code, out = sim.stop()
    assert code == 0, out


def test_push_reset_and_pause_services(rclpy_node, node_process):
    from std_srvs.srv import Trigger

    from bruce_msgs.srv import ApplyPush, StepSim

    sim = node_process(SIM, PARAMS / "sim.yaml", "-p", "wait_for_first_command:=false")
    node = rclpy_node
    push = node.create_client(ApplyPush, "sim/apply_push")
    reset = node.create_client(Trigger, "sim/reset")
    step = node.create_client(StepSim, "sim/step")
    assert spin_until(node, lambda: all(c.service_is_ready() for c in (push, reset, step)), 30.0)

    def call(client, req):
        fut = client.call_async(req)
        assert spin_until(node, fut.done, 10.0)
        return fut.result()

    req = ApplyPush.Request(duration=0.1)
    req.force.x = 12.0
    assert call(push, req).success
    req.body = "no_such_body"
    res = call(push, req)
    assert not res.success and "no body" in res.message
    assert call(reset, Trigger.Request()).success
    paused = call(step, StepSim.Request(pause=True, steps=0))
    t0 = paused.sim_time
    dt = control_period()
    probe = Probe(node)

    def ticks_seen(n):  # the paused sim keeps publishing its sensors: wait for n of them, not for a time
        probe.msgs["js"].clear()
        return spin_until(node, lambda: len(probe.msgs["js"]) >= n, 10.0)

    assert ticks_seen(50)
    assert call(step, StepSim.Request(pause=True, steps=0)).sim_time == pytest.approx(t0, abs=1.5 * dt)
    call(step, StepSim.Request(pause=True, steps=10))
    assert ticks_seen(50)  # 50 published ticks later the 10 steps are long done
    t1 = call(step, StepSim.Request(pause=True, steps=0)).sim_time
    assert t1 - t0 == pytest.approx(10 * dt, abs=1.5 * dt)
    resumed = call(step, StepSim.Request(pause=False))
    assert resumed.message == "running"
    code, out = sim.stop()
    assert code == 0, out


def test_bad_parameter_is_a_startup_error_naming_the_key(ros_domain):
    out = subprocess.run([sys.executable, "-m", SIM, "--ros-args", "--params-file", str(PARAMS / "sim.yaml"),
                          "-p", "terrain:=lava"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "bruce_sim.terrain" in out.stderr and "lava" in out.stderr


@pytest.mark.timeout(900)
def test_main_job_tour_with_pushes_on_the_full_graph(ros_domain, tmp_path):
    """The README's first command runs `bruce demo`: the scripted tour with the paper's four
    pushes on the full graph, recorded; summary, metrics, plot and bag at the end."""
    import json

    out = subprocess.run([sys.executable, "-m", "bruce_experiments.cli", "demo", "--out", str(tmp_path), "--no-video"],
                         capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    assert "bruce demo summary:" in out.stdout and "upright" in out.stdout
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert not m["fell"] and m["steps"] > 40 and m["distance_m"][0] > 1.5
    assert [mode for _t, mode in m["modes"]][-1] == 1  # standing again at the end
    assert (tmp_path / "fig4.png").stat().st_size > 10_000
    assert (tmp_path / "bag" / "metadata.yaml").exists()
    assert next((tmp_path / "bag").glob("*.mcap")).stat().st_size > 1e5


def _stand_for_10_s(rclpy_node, node_process, mode):
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry

    from bruce_common.ros_runtime import reliable_qos as _qos

    truth = []
    rclpy_node.create_subscription(Odometry, "sim/ground_truth", truth.append, _qos())
    hold = node_process("bruce_bringup.hold_node", PARAMS / "hold.yaml", "-p", "use_sim_time:=true")
    sim = node_process(SIM, PARAMS / "sim.yaml", "-p", f"time_mode:={mode}", "-p", "diagnostics_rate_hz:=2.0")
    diag = []  # the sim's own counts, for a failure's message (not the 500 Hz sensor streams: a load of their own)
    rclpy_node.create_subscription(DiagnosticArray, "/diagnostics", diag.append, _qos(10))

    def sim_time():
        return truth[-1].header.stamp.sec + truth[-1].header.stamp.nanosec * 1e-9 if truth else 0.0

    if not spin_until(rclpy_node, lambda: sim_time() >= 10.0, 120.0):
        # seen once in CI (sim time stayed 0): what each side saw, for the next time
        graph = {"joint_commands publishers": rclpy_node.count_publishers("joint_commands"),
                 "joint_commands subscribers": rclpy_node.count_subscribers("joint_commands"),
                 "joint_states subscribers": rclpy_node.count_subscribers("joint_states")}
        last = {kv.key: kv.value for kv in diag[-1].status[0].values} if diag else {}
        seen = {"truth messages": len(truth), "sim time": sim_time(), "sim diagnostics": last}
        outs = {name: p.stop()[1][-2000:] for name, p in (("hold", hold), ("sim", sim))}
        pytest.fail(f"sim time did not reach 10 s: {seen} {graph} {outs}")
    heights = [m.pose.pose.position.z for m in truth]
    assert min(heights) > 0.40, min(heights)
    if mode == "lockstep":  # params/sim.yaml's CPU pinning and SCHED_FIFO are for real time only
        import os

        assert os.sched_getscheduler(sim.proc.pid) == os.SCHED_OTHER
        assert os.sched_getaffinity(sim.proc.pid) == os.sched_getaffinity(0)
    code, out = sim.stop()
    assert code == 0, out


@pytest.mark.flaky(reruns=1)  # CI once (1 of ~12 runs): sim time stayed 0 for 120 s; the failure now says what each
def test_stands_under_pd_hold_for_10_s_in_lockstep(rclpy_node, node_process):  # side saw (the rerun summary shows it)
    _stand_for_10_s(rclpy_node, node_process, "lockstep")


@pytest.mark.slow
def test_stands_under_pd_hold_for_10_s_in_realtime(rclpy_node, node_process):
    """Opt-in: on a loaded 2-core machine a >20 ms command stall trips the watchdog (by design)."""
    _stand_for_10_s(rclpy_node, node_process, "realtime")


def test_a_command_stamped_ahead_of_the_sim_clock_is_rejected_and_lockstep_still_waits(rclpy_node, node_process):
    """Issue 15.1: a command from the future used to release lockstep for good (the sim then free-ran)."""
    node_process(SIM, PARAMS / "sim.yaml", "-p", "time_mode:=lockstep", "-p", "diagnostics_rate_hz:=20.0",
                 "-p", "lockstep_timeout_s:=5.0")
    probe = Probe(rclpy_node)
    answered = set()
    state = {"answer": True, "last": None}

    def control():
        for js in probe.msgs["js"]:
            t = js.header.stamp.sec + js.header.stamp.nanosec * 1e-9
            state["last"] = js.header.stamp
            if state["answer"] and t not in answered:
                answered.add(t)
                probe.pub.publish(probe.hold_command(js.header.stamp))
        probe.msgs["js"].clear()
        return len(answered) >= 100

    assert spin_until(rclpy_node, control, 60.0), len(answered)
    from builtin_interfaces.msg import Time

    last = state["last"]
    probe.pub.publish(probe.hold_command(Time(sec=last.sec + 1000, nanosec=last.nanosec)))
    state["answer"] = False  # from now on nobody answers: lockstep must wait

    def diag_future():
        control()
        return int(probe.diag()[0].get("future_commands", 0)) >= 1

    assert spin_until(rclpy_node, diag_future, 10.0), probe.diag()
    t0 = float(probe.diag()[0]["sim_time"])
    spin_until(rclpy_node, lambda: control() and False, 1.0)  # a second with no answers
    assert float(probe.diag()[0]["sim_time"]) - t0 <= 2 * control_period() + 1e-9, probe.diag()
    values = probe.diag()[0]
    assert int(values["rejected_commands"]) == int(values["future_commands"]) == 1


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_real_time_holds_time_until_the_first_command_then_runs_at_its_real_time_factor(rclpy_node, node_process):
    """wait_for_first_command (the default): the robot's time stays at 0, sensors published, until a valid command
    arrives, like a robot on its stand; then time runs paced to real_time_factor x the wall clock, which
    /diagnostics reports and the joint states' own stamps confirm (factor 0.25 here: the sim, and this test's probe
    that reads its sensors, have slack even on a loaded machine, so the pacing, not the machine, sets it; at 0.5 a
    fresh-clone CI run on a machine 4x slower than usual measured 0.44)."""
    import time

    factor = 0.25
    sim = node_process(SIM, PARAMS / "sim.yaml", "-p", f"real_time_factor:={factor}", "-p", "diagnostics_rate_hz:=5.0")
    node, probe = rclpy_node, Probe(rclpy_node)
    assert spin_until(node, lambda: len(probe.msgs["js"]) >= 50 and probe.msgs["diag"], 30.0)
    assert all(_stamp(js) == 0.0 for js in probe.msgs["js"]), "time ran before the first command"
    assert probe.diag()[0]["sim_time"] == "0.000"
    probe.pub.publish(probe.hold_command(probe.msgs["js"][-1].header.stamp))
    assert spin_until(node, lambda: _stamp(probe.msgs["js"][-1]) > 0.0, 10.0), "time did not start"
    # the pacing measured from the stamps: 1 s of the robot's time against the wall clock it took
    t0_sim, t0_wall = _stamp(probe.msgs["js"][-1]), time.monotonic()
    assert spin_until(node, lambda: _stamp(probe.msgs["js"][-1]) >= t0_sim + 1.0, 20.0)
    measured = (_stamp(probe.msgs["js"][-1]) - t0_sim) / (time.monotonic() - t0_wall)
    assert 0.9 * factor <= measured <= 1.04 * factor, measured
    n = len(probe.msgs["diag"])  # a report of a whole diagnostics period after the start
    assert spin_until(node, lambda: len(probe.msgs["diag"]) >= n + 2, 10.0)
    assert float(probe.diag()[0]["real_time_factor"]) == pytest.approx(measured, abs=0.06 * factor)
    code, out = sim.stop()
    assert code == 0, out
