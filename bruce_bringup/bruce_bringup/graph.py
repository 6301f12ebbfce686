"""The node graph of each launch profile, in one place (the CLI, the scenario runner and the benches
start it from here).

  sim      bruce-sim (MuJoCo, /clock) + the controllers, on simulated time
  hw       bruce-bear-driver + bruce-sensor-board + the controllers, on the system clock
  fake-hw  hw on bruce-fake-robot (the MuJoCo robot behind a fake BEAR chain on ptys)
The controllers: bruce-control (the estimator, the planner and the WBC as three nodes in one process, the
estimate and the plan handed over in memory: the in-process runner's tick, no DDS on the control loop).
``compose=False`` runs them as three separate processes instead (every hand-over over DDS). The list is in stop
order: controllers first, the robot's drivers next, the recorder last (the launcher starts it in reverse).
Every profile also runs bruce-state-publisher (/robot_description, /tf, /tf_static, /footstep_markers), and
``foxglove=True`` adds bruce-foxglove (a Foxglove WebSocket bridge): both stop first (they only watch).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from bruce_common.params import default_params_dir

from .launcher import NodeSpec, node_spec

PROFILES = ("sim", "hw", "fake-hw")
DEFAULT_FAKE_DIR = Path("/tmp/bruce_fake_robot")


@dataclass
class GraphOptions:
    profile: str = "sim"
    params: Path | None = None  # parameters directory (default: params/)
    lockstep: bool = False  # sim: lockstep instead of real time
    compose: bool = True  # estimator + WBC in one process (bruce-control)
    hold: bool = False  # a joint-PD stand hold (bruce-hold) instead of the planner and WBC
    record: Path | None = None  # record every topic to this bag directory
    namespace: str | None = None
    remap: list = field(default_factory=list)  # FROM:=TO, on every node
    viewer: bool = False
    fake_dir: Path | None = None  # fake-hw: where the fake robot links its ports
    sim_params: dict = field(default_factory=dict)  # -p overrides of the sim
    controller_params: dict = field(default_factory=dict)  # -p overrides of every controller node (wildcard)
    planner_params: dict = field(default_factory=dict)  # -p overrides of the planner only
    extra_ros_args: list = field(default_factory=list)  # every ROS node (e.g. -p control_rate_hz:=1000)
    state_publisher: bool = True  # bruce-state-publisher (/robot_description, /tf, /tf_static, /footstep_markers)
    foxglove: bool = False  # bruce-foxglove: the graph's topics on a Foxglove WebSocket
    foxglove_host: str = "127.0.0.1"  # its bind address (0.0.0.0: reachable from the network)
    foxglove_port: int = 8765


# The hardware profiles' DDS transport: UDP on loopback only, without Fast DDS's shared-memory transport. Measured
# on the fake-hw graph (real time, stand 30 s, walk 0.2 m/s 20 s): with the default transports a ~336 ms stall
# came around start-up, often right at STANDING (the controller then faults on a stale state); over UDP only it
# was not seen (why shared memory does this was not found). Walked the 20 s: 5 of 5 runs with UDP only in every
# process (the observer too: FASTDDS_BUILTIN_TRANSPORTS=UDPv4 in the shell), 1 of 3 with UDP for the graph's
# processes only (3 of 3 stood; the other two walked 19.3 and 17.9 s, then a 51-98 ms CPU stall), 0 to 2 of 3
# with the default transports. An explicit FASTDDS_BUILTIN_TRANSPORTS in the environment is kept. The sim profile
# keeps the default (that is what its real-time figures were measured with).
HW_DDS_ENV = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}


def _p(key: str, value) -> list:
    return ["-p", f"{key}:={str(value).lower() if isinstance(value, bool) else value}"]


def _params_args(values: dict) -> list:
    out = []
    for k, v in values.items():
        if v != "":
            out += _p(k, v)
    return out


def graph_specs(o: GraphOptions) -> list[NodeSpec]:
    if o.profile not in PROFILES:
        raise ValueError(f"unknown profile {o.profile!r} (known: {list(PROFILES)})")
    params_dir = Path(o.params) if o.params else default_params_dir()
    hw = o.profile in ("hw", "fake-hw")
    sim_time = not hw
    extra = list(o.extra_ros_args)
    if o.namespace:
        extra += ["-r", f"__ns:=/{o.namespace.strip('/')}"]
    for r in o.remap:
        extra += ["-r", r]
    # Lockstep runs unpinned (every CPU this launcher may use) on the normal scheduler: the real-time settings of
    # params/ are for real time. Pinned, the lockstep sim ran 1.6x real time and an observer in Python (the tests'
    # recorder, ~0.5 ms per message) lost 25-35 % of the 100 Hz samples; the planner in its own process fell
    # behind too. Under SCHED_FIFO a lockstep sim would outrun such observers the same way.
    unpin = (_p("cpu_affinity", sorted(os.sched_getaffinity(0))) + _p("sched_fifo_priority", 0)
             if o.lockstep and not hw else [])
    # The sim stamps a tick's joint states, IMU and foot switches alike: the estimator pairs them by stamp, and
    # reads them reliably (lockstep counts on every sample; the hardware's sensor streams are best effort)
    sync = [] if hw else ["-p", "bruce_estimator:sync_inputs_by_stamp:=true",
                          "-p", "bruce_estimator:sensor_qos_reliable:=true"]
    ctrl = unpin + sync + _params_args(o.controller_params) + extra
    specs: list[NodeSpec] = _viz_specs(o, params_dir, sim_time)
    if o.hold:
        hold_args = extra if hw else ["-p", "bruce_hold:sensor_qos_reliable:=true"] + extra
        specs.append(node_spec("hold", "bruce_bringup.hold_node", params_dir, use_sim_time=sim_time,
                               ros_args=hold_args))
        specs.append(node_spec("estimator", "bruce_estimator.node", params_dir, use_sim_time=sim_time,
                               ros_args=ctrl))
    else:
        planner_args = [a for k, v in o.planner_params.items() for a in ("-p", f"bruce_planner:{k}:={v}")]
        if o.compose:
            specs.append(NodeSpec("control", "bruce_bringup.control_container", params_dir / "wbc.yaml",
                                  ctrl + planner_args, use_sim_time=sim_time,
                                  more_params_files=[params_dir / "estimator.yaml", params_dir / "planner.yaml"]))
        else:
            specs.append(node_spec("wbc", "bruce_wbc.node", params_dir, use_sim_time=sim_time, ros_args=ctrl))
            specs.append(node_spec("planner", "bruce_planner.node", params_dir, use_sim_time=sim_time,
                                   ros_args=unpin + planner_args + extra))
            specs.append(node_spec("estimator", "bruce_estimator.node", params_dir, use_sim_time=sim_time,
                                   ros_args=ctrl))
    if not hw:
        sim_args = _p("time_mode", "lockstep" if o.lockstep else "realtime") + unpin + _params_args(o.sim_params)
        if o.viewer:
            sim_args += _p("viewer", True)
        specs.append(node_spec("sim", "bruce_sim.node", params_dir, ros_args=sim_args + extra))
        return _with_recorder(specs, o, sim_time)
    bus_args, sensor_args = list(extra), list(extra)
    if o.profile == "fake-hw":
        link = Path(o.fake_dir or DEFAULT_FAKE_DIR)
        # the fake answers from Python on shared cores: allow it later replies than a real chain
        bus_args += _p("port", link / "bear") + _p("bus_timeout_s", 0.01) + _p("ping_attempts", 100)
        sensor_args += _p("port", link / "sensors")
    specs.append(node_spec("sensor_board", "bruce_bear_driver.sensor_node", params_dir, ros_args=sensor_args))
    specs.append(node_spec("bear_driver", "bruce_bear_driver.node", params_dir, ros_args=bus_args))
    if o.profile == "fake-hw":
        specs.append(NodeSpec("fake_robot", "bruce_bear_driver.fake_robot",
                              argv=["--link-dir", str(link), "--params", str(params_dir)]))
    specs = _with_recorder(specs, o, sim_time)
    if "FASTDDS_BUILTIN_TRANSPORTS" not in os.environ:
        for sp in specs:
            sp.env = {**HW_DDS_ENV, **sp.env}
    return specs


def _viz_specs(o: GraphOptions, params_dir: Path, sim_time: bool) -> list[NodeSpec]:
    """The viewers, first in the stop order. They get the graph's namespace and remappings but not the -p
    values meant for the controllers (their parameters are their own schemas' defaults, or
    params/state_publisher.yaml if there is one). Neither subscribes /clock through rclpy's time source: the state
    publisher's /tf carries its inputs' stamps and its timer is steady; the bridge polls /clock (--sim-time)."""
    names = ["-r", f"__ns:=/{o.namespace.strip('/')}"] if o.namespace else []
    for r in o.remap:
        names += ["-r", r]
    specs = []
    if o.foxglove:
        argv = ["--host", str(o.foxglove_host), "--port", str(int(o.foxglove_port))]
        argv += ["--sim-time"] if sim_time else []
        specs.append(NodeSpec("foxglove", "bruce_viz.foxglove_bridge", argv=argv + ["--ros-args", *names]))
    if o.state_publisher:
        own = params_dir / "state_publisher.yaml"
        specs.append(NodeSpec("state_publisher", "bruce_viz.state_publisher", own if own.exists() else None, names))
    return specs


def _with_recorder(specs: list, o: GraphOptions, sim_time: bool) -> list:
    """The recorder last in the stop order (first started): it records the controllers' last commands."""
    if o.record is None:
        return specs
    return specs + [NodeSpec("record", "bruce_tools.recorder", argv=["-o", str(o.record)]
                             + (["--use-sim-time"] if sim_time else []))]
