"""Scenarios: one run of the walking robot with commands, pushes, terrain and model error,
measured against the sim's ground truth (``bruce scenario``).

Two execution modes drive the same cores:
  inproc  every core in this process, in lockstep (InprocRunner): fast, deterministic, no DDS
  graph   every node its own process over DDS, the sim in lockstep, use_sim_time
Both produce the same `Series` (time series sampled at the ground-truth rate) from which
`metrics()` computes metrics.json and `plot_fig4()` the paper's Fig. 4.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from bruce_common.qp import SOLVED
from bruce_wbc.modes import DAMPING as MODE_DAMPING
from bruce_wbc.modes import STANDING as MODE_STANDING
from bruce_wbc.modes import WALKING as MODE_WALKING

FALL_TILT_DEG = 45.0  # the vendor's fall threshold
FALL_BASE_HEIGHT = 0.2  # [m] torso below this = fallen
SETTLE_WINDOW_S = 1.0  # velocity metrics skip this long after every command change
PROBE_WINDOW_S = 0.1  # graph runs: the sim runs at most this far ahead of what the probe has heard [s]
PROBE_STALL_S = 20.0  # graph runs: no new sample for this long is an error [s of wall time]
PROBE_CALL_TIMEOUT_S = 30.0  # graph runs: a service call to the graph (mode, push, sim step) [s of wall time]


@dataclass
class Push:
    fx: float
    fy: float
    t0: float
    duration: float


# the paper's four pushes while walking 0.3 m/s (fx, fy [N], at t [s], for duration [s]): the main job's and
# the sysid walking comparison's
DEMO_PUSHES_SPEC = ((0.0, 12.0, 2.0, 0.1), (0.0, -12.0, 4.0, 0.1), (12.0, 0.0, 6.0, 0.1), (-12.0, 0.0, 8.0, 0.1))


def demo_pushes() -> list:
    return [Push(*p) for p in DEMO_PUSHES_SPEC]


@dataclass
class Scenario:
    duration: float = 10.0  # simulated seconds after t = 0
    commands: list = field(default_factory=lambda: [(0.0, 0.0, 0.0, 0.0)])  # (t_from, v_x, v_y, w_z)
    pushes: list = field(default_factory=list)
    walk_at: float | None = 1.0  # request WALKING at this time (None: stand only)
    stand_at: float | None = None  # request STANDING at this time
    damp_at: float | None = None  # request DAMPING at this time
    terrain: str = "flat"
    terrain_height: float = 0.01
    slope_deg: float = 5.0
    friction: float = 1.0
    mass_scale: float = 1.0
    sensor_noise: bool = False
    solver: str = "daqp"
    seed: int = 0
    sim_model_file: str = ""  # the simulated ("true") robot ('' nominal)
    model_file: str = ""  # the controllers' model (estimator, WBC; '' nominal)

    def command_at(self, t: float) -> tuple:
        cmd = (0.0, 0.0, 0.0)
        for t_from, vx, vy, wz in self.commands:
            if t >= t_from:
                cmd = (vx, vy, wz)
        return cmd

    def sim_overrides(self) -> dict:
        return {"terrain": self.terrain, "terrain_height": self.terrain_height, "terrain_seed": self.seed,
                "slope_deg": self.slope_deg, "friction": self.friction, "mass_scale": self.mass_scale,
                "sensor_noise": self.sensor_noise, "seed": self.seed, "model_file": self.sim_model_file}


def parse_cmd(text: str) -> list:
    """``VX,VY,WZ`` (from t = 0) or a file of lines ``t vx vy wz`` (# comments)."""
    path = Path(text)
    if path.is_file():
        rows = []
        for line in path.read_text().splitlines():
            line = line.split("#", 1)[0].strip()
            if line:
                vals = [float(v) for v in line.replace(",", " ").split()]
                if len(vals) != 4:
                    raise ValueError(f"{path}: each line is 't vx vy wz', got {line!r}")
                rows.append(tuple(vals))
        return sorted(rows)
    vals = [float(v) for v in text.split(",")]
    if len(vals) != 3:
        raise ValueError(f"--cmd takes VX,VY,WZ or a file, got {text!r}")
    return [(0.0, *vals)]


def parse_push(text: str) -> Push:
    vals = [float(v) for v in text.split(",")]
    if len(vals) != 4 or vals[3] <= 0:
        raise ValueError(f"--push takes FX,FY,T0,DUR with DUR > 0, got {text!r}")
    return Push(*vals)


@dataclass
class Series:
    """Sampled time series of one run (world frame, SI)."""

    t: list = field(default_factory=list)
    com: list = field(default_factory=list)  # true CoM (3)
    dcm: list = field(default_factory=list)  # estimated DCM (2)
    feet: list = field(default_factory=list)  # sole x, y: left, right (4)
    base: list = field(default_factory=list)  # true base position (3)
    yaw: list = field(default_factory=list)
    tilt: list = field(default_factory=list)  # [deg]
    step_duration: list = field(default_factory=list)  # planned T* (nan while not walking)
    stance: list = field(default_factory=list)  # 0 left, 1 right, -1 none
    push: list = field(default_factory=list)
    est_ori_err_deg: list = field(default_factory=list)
    est_vel_err: list = field(default_factory=list)
    est_com_err: list = field(default_factory=list)
    touchdowns: list = field(default_factory=list)  # (t, duration of the finished step)
    wbc_us: list = field(default_factory=list)  # per-tick (inproc) or published p99s (graph)
    planner_us: list = field(default_factory=list)
    swing_err: list = field(default_factory=list)  # |ankle reference - ankle| of the swing foot [m] (inproc)
    deadline_misses: int = 0
    qp_failures: int = 0
    modes: list = field(default_factory=list)  # (t, controller mode) at every change
    wall_s: float = 0.0
    fell: bool = False
    terrain_moved_m: float | None = None  # how far the loose boards slid, summed (inproc; None on the graph)
    gait_steps: list = field(default_factory=list)  # per-step diagnostics against the LIPM (inproc, gaitdiag)
    gait_summary: dict = field(default_factory=dict)
    streams: dict = field(default_factory=dict)  # graph: per topic the probe heard, [count, first, last stamp [s]]


# ---------------------------------------------------------------------------------------------
def run_inproc(sc: Scenario, params_dir: Path | None = None, progress=None, decimation: int = 5,
               planner_overrides: dict | None = None, estimator_overrides: dict | None = None,
               wbc_overrides: dict | None = None) -> Series:
    from .inproc import InprocRunner

    runner = InprocRunner(params_dir, sim_overrides=sc.sim_overrides(),
                          planner_overrides={"solver": sc.solver, **(planner_overrides or {})},
                          wbc_overrides={"solver": sc.solver, "model_file": sc.model_file, **(wbc_overrides or {})},
                          estimator_overrides={"model_file": sc.model_file, **(estimator_overrides or {})})
    for p in sc.pushes:
        runner.schedule_push(p.t0, (p.fx, p.fy, 0.0), p.duration)
    t_wall = time.monotonic()
    next_report = 1.0
    stood = False
    mode = MODE_STANDING
    modes = [(0.0, MODE_STANDING)]
    while runner.sim.time < sc.duration - 1e-9 and not runner.log.fell:
        t = runner.sim.time
        runner.set_command(*sc.command_at(t))
        if sc.walk_at is not None and t >= sc.walk_at and mode == MODE_STANDING and not stood:
            runner.start_walking()
            mode = MODE_WALKING
            modes.append((t, mode))
        if sc.stand_at is not None and t >= sc.stand_at and mode == MODE_WALKING:
            runner.stop_walking()
            stood, mode = True, MODE_STANDING
            modes.append((t, mode))
        if sc.damp_at is not None and t >= sc.damp_at and mode != MODE_DAMPING:
            mode = MODE_DAMPING
            modes.append((t, mode))
            runner.damp()
        runner.tick()
        if progress and runner.sim.time >= next_report:
            next_report += 1.0
            progress(runner.sim.time, time.monotonic() - t_wall)
    lg = runner.log
    s = Series()
    idx = range(0, len(lg.t), decimation)
    for name in ("t", "com", "dcm", "feet", "base", "yaw", "tilt", "step_duration", "stance", "push",
                 "est_ori_err_deg", "est_vel_err", "est_com_err"):
        src = getattr(lg, name)
        setattr(s, name, [src[i] for i in idx if i < len(src)])
    s.touchdowns = list(lg.touchdowns)
    s.wbc_us, s.planner_us, s.swing_err = list(lg.wbc_us), list(lg.planner_us), list(lg.swing_err)
    period_us = 1e6 / runner.wp.control_rate_hz
    s.deadline_misses = int(sum(1 for u in lg.wbc_us if u > period_us))
    s.qp_failures = int(sum(1 for st in lg.qp_status if st != SOLVED)) + runner.planner.qp_failures
    s.modes = modes
    s.fell = lg.fell
    s.terrain_moved_m = runner.sim.terrain_moved()
    s.gait_steps, s.gait_summary = runner.gait.steps, runner.gait.summary()
    s.wall_s = time.monotonic() - t_wall
    return s


# ---------------------------------------------------------------------------------------------
def run_graph(sc: Scenario, params_dir: Path | None = None, progress=None, log_dir: Path | None = None,
              wall_timeout: float = 900.0, record: Path | None = None) -> Series:
    """The four nodes as processes over DDS (sim in lockstep), driven by a scenario node here."""
    import rclpy
    from geometry_msgs.msg import Point, PointStamped, Twist, Vector3
    from nav_msgs.msg import Odometry
    from rclpy.node import Node

    from bruce_bringup.graph import GraphOptions, graph_specs
    from bruce_bringup.launcher import Launcher
    from bruce_common.ros_runtime import reliable_qos
    from bruce_description import model as desc
    from bruce_msgs.msg import ControllerStatus, FootstepPlan, RobotState
    from bruce_msgs.srv import ApplyPush, SetMode, StepSim

    model = {"model_file": sc.model_file} if sc.model_file else {}
    # the sim starts paused: this probe runs it, in chunks, once it hears the controller and the ground truth, so
    # it sees every mode change from the start (lockstep runs faster than discovery)
    specs = graph_specs(GraphOptions(profile="sim", params=params_dir, lockstep=True, record=record,
                                     sim_params={**sc.sim_overrides(), "start_paused": True},
                                     controller_params={"solver": sc.solver, **model},
                                     planner_params={"solver": sc.solver}))
    from bruce_common.params import default_params_dir, load_node_params
    from bruce_estimator.config import ESTIMATOR_PARAMS
    from bruce_estimator.config import NODE_NAME as ESTIMATOR
    from bruce_sim.config import NODE_NAME as SIM
    from bruce_sim.config import SIM_PARAMS

    pdir = Path(params_dir) if params_dir else default_params_dir()
    sim_p = load_node_params(SIM, SIM_PARAMS, pdir / "sim.yaml")
    period = 1.0 / sim_p["control_rate_hz"]
    state_rate = load_node_params(ESTIMATOR, ESTIMATOR_PARAMS, pdir / "estimator.yaml")["composed_state_rate_hz"]
    rates = {"sim/ground_truth": sim_p["ground_truth_rate_hz"], "sim/com": sim_p["ground_truth_rate_hz"],
             "robot_state": state_rate}  # the probe's streams, each published on its rate's multiples of time
    launcher = Launcher(specs, log_dir=log_dir, quiet=True)
    launcher.start()
    rclpy.init()
    node = Node("bruce_scenario")
    robot = desc.default_model()
    import pinocchio as pin

    pdata = robot.pin_model.createData()
    sole_ids = [robot.frame_id(desc.SOLE_FRAMES[side]) for side in "lr"]
    s = Series()
    state = {"gt": {}, "com": {}, "est": {}, "plan": None, "clock": 0.0, "mode": None, "wbc": None,
             "planner": None, "last_td": None}

    def stamp_ns(h):
        return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec

    def heard_at(topic: str, k: int):
        c = s.streams.setdefault(topic, [0, k * 1e-9, k * 1e-9])
        c[0] += 1
        c[2] = k * 1e-9

    def on_state(m: RobotState):
        k = stamp_ns(m.header)
        heard_at("robot_state", k)
        if m.valid:  # kept until the ground truth of the same stamp arrives (or it is a second old)
            state["est"][k] = m
            match(k)

    def on_com(m: PointStamped):
        k = stamp_ns(m.header)
        heard_at("sim/com", k)
        state["com"][k] = m.point
        match(k)  # the last of the three to arrive completes the sample, whichever it is

    def on_gt(m: Odometry):
        k = stamp_ns(m.header)
        heard_at("sim/ground_truth", k)
        state["clock"] = k * 1e-9
        state["gt"][k] = m
        rot = desc.quat_to_matrix_wxyz(np.array([m.pose.pose.orientation.w, m.pose.pose.orientation.x,
                                                 m.pose.pose.orientation.y, m.pose.pose.orientation.z]))
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, rot[2, 2]))))
        if state["mode"] != MODE_DAMPING and (m.pose.pose.position.z < FALL_BASE_HEIGHT or tilt > FALL_TILT_DEG):
            s.fell = True  # from the ground truth alone: also when the estimate is gone
        match(k)

    def match(k: int):
        """One sample when the ground truth, the CoM and the estimate of stamp k have all arrived
        (they come from different processes, in any order)."""
        m, est, com = state["gt"].get(k), state["est"].get(k), state["com"].get(k)
        if m is None or est is None or com is None:
            return
        for d in (state["gt"], state["est"], state["com"]):
            for old in [key for key in d if key <= k - 1_000_000_000 or key == k]:
                del d[old]
        pp, o = m.pose.pose.position, m.pose.pose.orientation
        rot = desc.quat_to_matrix_wxyz(np.array([o.w, o.x, o.y, o.z]))
        s.t.append(k * 1e-9)
        s.base.append(np.array([pp.x, pp.y, pp.z]))
        s.com.append(np.array([com.x, com.y, com.z]))
        s.yaw.append(math.atan2(rot[1, 0], rot[0, 0]))
        s.tilt.append(math.degrees(math.acos(max(-1.0, min(1.0, rot[2, 2])))))
        eo = est.base_pose.orientation
        erot = desc.quat_to_matrix_wxyz(np.array([eo.w, eo.x, eo.y, eo.z]))
        c = (np.trace(erot.T @ rot) - 1.0) / 2.0
        s.est_ori_err_deg.append(math.degrees(math.acos(max(-1.0, min(1.0, c)))))
        ev, tv = est.base_twist.linear, m.twist.twist.linear
        s.est_vel_err.append(math.dist((ev.x, ev.y, ev.z), (tv.x, tv.y, tv.z)))
        ec = est.com_position
        s.est_com_err.append(math.dist((ec.x, ec.y, ec.z), (com.x, com.y, com.z)))
        s.dcm.append(np.array([est.dcm.x, est.dcm.y]))
        ep = est.base_pose.position
        q = np.r_[ep.x, ep.y, ep.z, eo.x, eo.y, eo.z, eo.w, np.asarray(est.q)]
        pin.framesForwardKinematics(robot.pin_model, pdata, q)
        s.feet.append(np.array([pdata.oMf[f].translation[i] for f in sole_ids for i in (0, 1)]))
        plan = state["plan"]
        walking = plan is not None and state["mode"] == MODE_WALKING
        s.step_duration.append(plan.step_duration if walking else math.nan)
        s.stance.append(plan.stance_side if walking else -1)
        s.push.append(any(pu.t0 <= k * 1e-9 < pu.t0 + pu.duration for pu in sc.pushes))

    def on_plan(m: FootstepPlan):
        prev = state["plan"]
        if m.touchdown and prev is not None and state["last_td"] != m.step_count:
            s.touchdowns.append((stamp_ns(m.header) * 1e-9, prev.step_duration))
            state["last_td"] = m.step_count
        state["plan"] = m

    def on_status(m: ControllerStatus):
        if m.mode != state["mode"]:
            s.modes.append((state["clock"], int(m.mode)))
        state["mode"] = int(m.mode)
        state["wbc"] = m
        if m.tick_time_us_p99 > 0:
            s.wbc_us.append(m.tick_time_us_p99)

    def on_planner(m: ControllerStatus):
        state["planner"] = m

    qos = reliable_qos(5000)  # deep: this probe may fall behind on a loaded machine; late is fine, lost is not
    node.create_subscription(RobotState, "robot_state", on_state, qos)
    node.create_subscription(PointStamped, "sim/com", on_com, qos)
    node.create_subscription(Odometry, "sim/ground_truth", on_gt, qos)
    node.create_subscription(FootstepPlan, "footstep_plan", on_plan, qos)
    node.create_subscription(ControllerStatus, "controller_status", on_status, reliable_qos(10))
    node.create_subscription(ControllerStatus, "planner/status", on_planner, reliable_qos(10))
    cmd_pub = node.create_publisher(Twist, "cmd_vel", reliable_qos(10))
    set_mode = node.create_client(SetMode, "controller/set_mode")
    push_cli = node.create_client(ApplyPush, "sim/apply_push")
    step_cli = node.create_client(StepSim, "sim/step")
    pending_pushes = sorted(sc.pushes, key=lambda pu: pu.t0)
    requests = sorted([(t, m) for t, m in ((sc.walk_at, MODE_WALKING), (sc.stand_at, MODE_STANDING),
                                           (sc.damp_at, MODE_DAMPING)) if t is not None])
    t_wall = time.monotonic()
    next_report, last_cmd_pub = 1.0, -1.0

    def check_graph(what: str):
        if launcher.dead():
            raise RuntimeError(f"node(s) {launcher.dead()} exited {what}")
        if time.monotonic() - t_wall > wall_timeout:
            raise TimeoutError(f"scenario wall-clock timeout after {wall_timeout:.0f} s ({what})")

    def call(client, request, what: str):
        """A service call to the graph, waited for (the sim is paused meanwhile)."""
        t0 = time.monotonic()
        while not client.service_is_ready():
            rclpy.spin_once(node, timeout_sec=0.01)
            check_graph(what)
            if time.monotonic() - t0 > PROBE_CALL_TIMEOUT_S:
                raise TimeoutError(f"{what}: service not available after {PROBE_CALL_TIMEOUT_S:.0f} s")
        future = client.call_async(request)
        while not future.done():
            rclpy.spin_once(node, timeout_sec=0.01)
            check_graph(what)
            if time.monotonic() - t0 > PROBE_CALL_TIMEOUT_S:
                raise TimeoutError(f"{what}: no response after {PROBE_CALL_TIMEOUT_S:.0f} s")
        return future.result()

    def publish_cmd(t: float):
        vx, vy, wz = sc.command_at(t)
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = float(vx), float(vy), float(wz)
        cmd_pub.publish(msg)

    # The probe is part of the lockstep. The sim runs only PROBE_WINDOW_S ahead of what the probe has heard:
    # beside a lockstep graph that did not wait for it, the probe fell seconds behind on a loaded machine and the
    # publishers' keep-last histories overwrote what it had not read (a 2 s standing run beside a CPU hog kept 83
    # of its 200 samples). The sim also stops at the scenario's events (mode requests, pushes, command changes),
    # which are sent to it paused there: they land at the same tick whatever the load.
    final = round(sc.duration / period)
    event_ticks = {round(t / period) for t in [*(t for t, _m in requests), *(pu.t0 for pu in sc.pushes),
                                               *(c[0] for c in sc.commands)]} | {final}
    window = max(1, round(PROBE_WINDOW_S / period))

    def heard_up_to(tick: int) -> bool:
        """The probe has every stream's last sample due at or before this tick."""
        t = tick * period
        return all(s.streams.get(topic, (0, 0.0, -math.inf))[2] >= math.floor(t * rate + 1e-6) / rate - 1e-6
                   for topic, rate in rates.items())

    def sim_reached(tick: int) -> bool:
        return call(step_cli, StepSim.Request(pause=True, steps=0), "sim time").sim_time >= tick * period - 1e-9

    def at_event(tick: int):
        """The sim paused at this tick: the scenario's requests of this instant."""
        t = tick * period
        while requests and requests[0][0] <= t + 1e-9:
            call(set_mode, SetMode.Request(mode=requests.pop(0)[1]), f"mode request at t = {t:.3f} s")
        while pending_pushes and pending_pushes[0].t0 <= t + 1e-9:
            pu = pending_pushes.pop(0)
            call(push_cli, ApplyPush.Request(force=Vector3(x=pu.fx, y=pu.fy, z=0.0), point=Point(),
                                             duration=pu.duration), f"push at t = {t:.3f} s")
        publish_cmd(t)

    try:
        while not (state["wbc"] is not None and state["gt"] and state["com"]):  # the probe hears the graph
            rclpy.spin_once(node, timeout_sec=0.01)
            check_graph("before the scenario started")
        at_event(0)
        requested, t_heard, t_progress = 0, -math.inf, time.monotonic()
        while not s.fell:
            rclpy.spin_once(node, timeout_sec=0.01)
            check_graph(f"during the scenario (t = {state['clock']:.3f} s)")
            if requested >= final and heard_up_to(final):
                break
            # (t = 0 is not waited for: the estimate of the held instant goes out once, maybe before the probe
            # matched; the probe heard the graph above)
            caught_up = requested == 0 or heard_up_to(requested if requested in event_ticks else requested - window)
            if requested < final and caught_up:
                if requested in event_ticks and requested > 0:
                    if not sim_reached(requested):
                        continue
                    at_event(requested)
                end = min([requested + window] + [e for e in event_ticks if e > requested])
                call(step_cli, StepSim.Request(pause=True, steps=end - requested), "sim step")
                requested = end
            t_now = min((c[2] for c in s.streams.values()), default=-math.inf)
            if t_now > t_heard:
                t_heard, t_progress = t_now, time.monotonic()
            elif time.monotonic() - t_progress > PROBE_STALL_S:
                stalled = {topic: s.streams.get(topic, (0, None, None))[2] for topic in rates}
                raise TimeoutError(f"no new samples for {PROBE_STALL_S:.0f} s (last stamps: {stalled})")
            if state["clock"] - last_cmd_pub >= 0.02:
                publish_cmd(state["clock"])
                last_cmd_pub = state["clock"]
            if progress and state["clock"] >= next_report:
                next_report += 1.0
                progress(state["clock"], time.monotonic() - t_wall)
        if state["wbc"] is not None:
            s.deadline_misses = int(state["wbc"].deadline_misses)
            s.qp_failures = int(state["wbc"].qp_failures)
        if state["planner"] is not None:
            s.qp_failures += int(state["planner"].qp_failures)
            s.planner_us = [state["planner"].qp_solve_time_us]
    finally:
        s.wall_s = time.monotonic() - t_wall
        node.destroy_node()
        rclpy.try_shutdown()
        launcher.shutdown()
    order = np.argsort(s.t, kind="stable")  # samples complete in arrival order
    for name in ("t", "com", "dcm", "feet", "base", "yaw", "tilt", "step_duration", "stance", "push",
                 "est_ori_err_deg", "est_vel_err", "est_com_err"):
        vals = getattr(s, name)
        setattr(s, name, [vals[i] for i in order])
    return s


# ---------------------------------------------------------------------------------------------
def _p99(values) -> float:
    return float(np.percentile(values, 99)) if len(values) else math.nan


def velocity_segments(sc: Scenario, s: Series) -> list:
    """Mean body-frame velocity per constant-command segment of the walk (settling skipped): the CoM's path in
    the body frame over the segment's time (on a straight walk, the displacement over the time)."""
    t = np.asarray(s.t)
    if len(t) < 3:
        return []
    com, yaw = np.asarray(s.com), np.unwrap(np.asarray(s.yaw))
    walk_from = sc.walk_at if sc.walk_at is not None else math.inf
    walk_to = min(x for x in (sc.stand_at, sc.damp_at, sc.duration, t[-1]) if x is not None)
    bounds = sorted({max(c[0], walk_from) for c in sc.commands} | {walk_from})
    bounds = [b for b in bounds if b < walk_to] + [walk_to]
    out = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        i0, i1 = np.searchsorted(t, a + SETTLE_WINDOW_S), np.searchsorted(t, b) - 1
        if i1 - i0 < 10:
            continue
        # the CoM's increments, each in the body frame of its own instant, summed: walking on an arc, the chord
        # between the ends in the mean heading's frame measured 0.20 m/s for 0.3 m/s at 0.5 rad/s (7 s: 3.5 rad)
        d = np.diff(com[i0:i1 + 1, :2], axis=0)
        heading = 0.5 * (yaw[i0:i1] + yaw[i0 + 1:i1 + 1])
        c, sn = np.cos(heading), np.sin(heading)
        dt = t[i1] - t[i0]
        vb = np.array([np.sum(c * d[:, 0] + sn * d[:, 1]), np.sum(-sn * d[:, 0] + c * d[:, 1])]) / dt
        wz = (yaw[i1] - yaw[i0]) / dt
        cmd = sc.command_at(0.5 * (a + b))
        out.append({"t0": float(t[i0]), "t1": float(t[i1]), "cmd": [float(v) for v in cmd],
                    "measured": [float(vb[0]), float(vb[1]), float(wz)],
                    "vel_error_mps": float(math.hypot(vb[0] - cmd[0], vb[1] - cmd[1])),
                    "yaw_rate_error": float(wz - cmd[2])})
    return out


def metrics(sc: Scenario, s: Series) -> dict:
    t = np.asarray(s.t)
    base = np.asarray(s.base) if s.base else np.zeros((1, 3))
    durations = [d for _t, d in s.touchdowns]
    segs = velocity_segments(sc, s)
    i_walk = int(np.searchsorted(t, sc.walk_at)) if (sc.walk_at is not None and len(t)) else 0
    i_walk = min(i_walk, len(base) - 1)
    return {
        "fell": bool(s.fell),
        "terrain_moved_m": s.terrain_moved_m,
        "duration_s": float(t[-1]) if len(t) else 0.0,
        "wall_s": round(s.wall_s, 2),
        "distance_m": [float(base[-1, 0] - base[i_walk, 0]), float(base[-1, 1] - base[i_walk, 1])],
        "mean_velocity": segs[-1]["measured"] if segs else None,
        "commanded_velocity": segs[-1]["cmd"] if segs else None,
        "vel_error_mps": max((g["vel_error_mps"] for g in segs), default=None),
        "yaw_rate_error_max": max((abs(g["yaw_rate_error"]) for g in segs), default=None),
        "velocity_segments": segs,
        "max_tilt_deg": float(max(s.tilt)) if s.tilt else None,
        "steps": len(s.touchdowns),
        "min_step_duration_s": float(min(durations)) if durations else None,
        "max_step_duration_s": float(max(durations)) if durations else None,
        "wbc_tick_us_p99": _p99(s.wbc_us) if len(s.wbc_us) > 50 else (max(s.wbc_us) if s.wbc_us else None),
        "planner_tick_us_p99": _p99(s.planner_us) if s.planner_us else None,
        "deadline_misses": int(s.deadline_misses),
        "swing_err_mm_p50": float(np.percentile(s.swing_err, 50) * 1e3) if s.swing_err else None,
        "swing_err_mm_p99": float(np.percentile(s.swing_err, 99) * 1e3) if s.swing_err else None,
        "qp_failures": int(s.qp_failures),
        "est_orientation_err_deg_max": float(max(s.est_ori_err_deg)) if s.est_ori_err_deg else None,
        "est_vel_err_rms_mps": float(np.sqrt(np.mean(np.square(s.est_vel_err)))) if s.est_vel_err else None,
        "est_com_err_m_max": float(max(s.est_com_err)) if s.est_com_err else None,
        "modes": s.modes,
        "gait": s.gait_summary or None,  # in-process only: bruce_experiments.gaitdiag
        "t_star_at_bound_fraction": s.gait_summary.get("t_star_at_bound_fraction") if s.gait_summary else None,
        "gait_steps": s.gait_steps or None,
        "scenario": {k: v for k, v in asdict(sc).items()},
    }


def plot_fig4(sc: Scenario, s: Series, path: Path, title: str = "") -> None:
    """The paper's Fig. 4: CoM, DCM, feet in x and y; the adapted step duration with the
    stance phases and the pushes shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(s.t)
    com, dcm, feet = np.asarray(s.com), np.asarray(s.dcm), np.asarray(s.feet)
    stance, push = np.asarray(s.stance), np.asarray(s.push, dtype=bool)
    fig, axes = plt.subplots(3, 1, figsize=(10, 8.5), sharex=True)

    def shade(ax, mask, color, alpha, label=None):
        edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
        for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
            ax.axvspan(t[a], t[min(b, len(t) - 1)], color=color, alpha=alpha, lw=0, label=label if k == 0 else None)

    for ax, i, name in ((axes[0], 0, "x"), (axes[1], 1, "y")):
        ax.plot(t, com[:, i], "k", lw=1.5, label="CoM (true)")
        ax.plot(t, dcm[:, i], "m", lw=1.0, label="DCM (estimated)")
        ax.plot(t, feet[:, i], "b", lw=1.0, label="left foot")
        ax.plot(t, feet[:, 2 + i], "r", lw=1.0, label="right foot")
        shade(ax, push, "orange", 0.35, "push")
        ax.set_ylabel(f"{name} [m]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=8, ncol=5)
    ax = axes[2]
    ax.plot(t, s.step_duration, "k", lw=1.2, label="adapted step duration T*")
    shade(ax, stance == 0, "tab:blue", 0.12, "left stance")
    shade(ax, stance == 1, "tab:red", 0.12, "right stance")
    shade(ax, push, "orange", 0.35)
    ax.set_ylabel("T* [s]")
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8, ncol=3)
    fig.suptitle(title or "BRUCE scenario")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(sc: Scenario, out: Path, mode: str = "graph", params_dir: Path | None = None, quiet: bool = False,
        title: str = "", record: Path | None = None) -> dict:
    out.mkdir(parents=True, exist_ok=True)

    def progress(t_sim, t_wall):
        if not quiet:
            print(f"  scenario: t = {t_sim:5.1f} / {sc.duration:.1f} s sim, {t_wall:5.1f} s wall", flush=True)

    if mode == "inproc":
        s = run_inproc(sc, params_dir, progress)
    else:
        s = run_graph(sc, params_dir, progress, log_dir=out / "logs", record=record)
    m = metrics(sc, s)
    m["mode"] = mode
    (out / "metrics.json").write_text(json.dumps(m, indent=2, default=float))
    if len(s.t) > 2:
        plot_fig4(sc, s, out / "fig4.png", title)
    if len(s.gait_steps) > 2:
        from .gaitdiag import plot

        plot(s.gait_steps, out / "gait.png", title)
    return m
