"""`bruce bench estimator`: the core's update time per sample (in-process, recorded sim samples), and the node on
the real-time sim at the control rate: estimates per simulated second and its update time as it runs, the
message read included (from its /diagnostics)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from bruce_bringup.hold_node import hold_command
from bruce_bringup.launcher import Launcher, node_spec
from bruce_common.params import load_node_params

from . import machine
from .bench_sim import percentiles

TARGET_P99_US = 100.0  # issue 14: the estimator update, the message conversion included


def bench_core(seconds: float, params_dir=None) -> dict:
    from bruce_estimator.config import ESTIMATOR_PARAMS
    from bruce_estimator.config import NODE_NAME as EST
    from bruce_estimator.core import ComplementaryEstimator, EstimatorSample
    from bruce_sim.config import NODE_NAME as SIM
    from bruce_sim.config import SIM_PARAMS
    from bruce_sim.physics import SimPhysics

    d = Path(params_dir) if params_dir else None
    sim = SimPhysics(load_node_params(SIM, SIM_PARAMS, d / "sim.yaml" if d else None, {"sensor_noise": True}))
    est = ComplementaryEstimator(load_node_params(EST, ESTIMATOR_PARAMS, d / "estimator.yaml" if d else None))
    hold = hold_command(params_dir, sim.robot)
    samples = []
    for _ in range(int(seconds / sim.control_period)):  # record first: time the estimator alone
        sim.set_command(hold)
        sim.step()
        s = sim.sensors()
        samples.append(EstimatorSample(s.time, s.q, s.dq, s.gyro, s.accel, s.contacts))
    us = np.empty(len(samples))
    clock = time.perf_counter
    ref = machine.Reference()
    for i, s in enumerate(samples):
        t0 = clock()
        est.update(s)
        us[i] = (clock() - t0) * 1e6
        ref.tick()
    return {"samples": len(samples), "update_us": percentiles(us), "target_p99_us": TARGET_P99_US,
            "machine_reference_us": ref.result(), "with_message_read": _core_with_message_read(samples, params_dir)}


def _core_with_message_read(samples, params_dir=None) -> dict:
    """The same samples as the sim's CDR messages (serialized once, beforehand), read as the node reads them
    (bruce_common.cdr: the IMU, the foot switches, the joint state, the joints put in the model's order), then
    the update: the node's path without the executor. A fresh estimator, so the state sequence is the same."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu, JointState

    from bruce_common import cdr
    from bruce_description import model as desc
    from bruce_description.joint_order import JointOrder
    from bruce_estimator.config import ESTIMATOR_PARAMS
    from bruce_estimator.config import NODE_NAME as EST
    from bruce_estimator.core import ComplementaryEstimator, EstimatorSample
    from bruce_msgs.msg import FootContacts

    d = Path(params_dir) if params_dir else None
    est = ComplementaryEstimator(load_node_params(EST, ESTIMATOR_PARAMS, d / "estimator.yaml" if d else None))
    wire = []
    for s in samples:
        sec, nsec = int(s.time), int(round((s.time % 1.0) * 1e9))
        js = JointState(name=list(desc.JOINT_NAMES), position=s.q.tolist(), velocity=s.dq.tolist(),
                        effort=[0.0] * desc.N_JOINTS)
        imu = Imu()
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = (float(v) for v in s.gyro)
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = (float(v) for v in s.accel)
        c = FootContacts(left_toe=bool(s.contacts[0]), left_heel=bool(s.contacts[1]), right_toe=bool(s.contacts[2]),
                         right_heel=bool(s.contacts[3]))
        for m in (js, imu, c):
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        wire.append((serialize_message(imu), serialize_message(c), serialize_message(js)))
    reader = cdr.NamedArrays(2, with_u8=False)
    contacts = np.zeros(4, dtype=bool)
    order = JointOrder()
    us = np.empty(len(wire))
    clock = time.perf_counter
    ref = machine.Reference()
    for i, (imu_b, c_b, js_b) in enumerate(wire):
        t0 = clock()
        _s, _n, gyro, accel = cdr.read_imu(imu_b)
        _s, _n, contacts[:] = cdr.read_foot_contacts(c_b)
        sec, nsec, _mode, names, (pos, vel) = reader.read(js_b)
        q, dq = order.take(names, pos, vel)
        est.update(EstimatorSample(sec + nsec * 1e-9, q, dq, gyro, accel, contacts))
        us[i] = (clock() - t0) * 1e6
        ref.tick()
    return {"samples": len(wire), "update_us": percentiles(us), "target_p99_us": TARGET_P99_US,
            "machine_reference_us": ref.result()}


def bench_node(wall_seconds: float, params_dir=None, domain_id: int = 78) -> dict:
    import rclpy
    from rclpy.node import Node

    from bruce_tools.monitor import TopicMonitor

    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    specs = [node_spec("estimator", "bruce_estimator.node", params_dir, use_sim_time=True),
             node_spec("hold", "bruce_bringup.hold_node", params_dir, use_sim_time=True),
             node_spec("sim", "bruce_sim.node", params_dir, ros_args=["-p", "time_mode:=realtime"])]
    launcher = Launcher(specs, env=dict(os.environ), quiet=True)
    launcher.start()
    rclpy.init()
    node = Node("bench_estimator_monitor")
    mon = TopicMonitor(node, {"/robot_state": ("bruce_msgs.msg", "RobotState"),
                              "/diagnostics": ("diagnostic_msgs.msg", "DiagnosticArray")})
    try:
        t_end = time.monotonic() + 30.0
        while mon.counts["/robot_state"] < 100 and time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
        c0, t0 = mon.counts["/robot_state"], time.monotonic()
        s0 = mon.last["/robot_state"].header.stamp
        while time.monotonic() - t0 < wall_seconds:
            rclpy.spin_once(node, timeout_sec=0.05)
        c1, t1 = mon.counts["/robot_state"], time.monotonic()
        s1 = mon.last["/robot_state"].header.stamp
        sim_dt = (s1.sec - s0.sec) + (s1.nanosec - s0.nanosec) * 1e-9
        est_diag = mon.diagnostics_values("bruce_estimator")
        rate = load_node_params("bruce_sim", __import__("bruce_sim.config", fromlist=["SIM_PARAMS"]).SIM_PARAMS,
                                Path(params_dir) / "sim.yaml" if params_dir else None).control_rate_hz
        return {"wall_seconds": t1 - t0, "estimates_received": c1 - c0,
                "received_rate_hz": (c1 - c0) / (t1 - t0), "estimates_per_sim_second": (c1 - c0) / max(sim_dt, 1e-9),
                "input_rate_hz": rate, "update_us_p50": float(est_diag.get("update_us_p50", "nan")),
                "update_us_p99": float(est_diag.get("update_us_p99", "nan")), "estimator_diagnostics": est_diag}
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        launcher.shutdown()


def run(out: Path, seconds: float = 10.0, params_dir=None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    print(f"[bench estimator] core update time on {seconds:.0f} s of recorded sim samples ...", flush=True)
    core = bench_core(seconds, params_dir)
    print(f"[bench estimator] node on the real-time sim (control-rate input), {seconds:.0f} s ...", flush=True)
    node = bench_node(seconds, params_dir)
    res = {"core": core, "node": node}
    (out / "estimator.json").write_text(json.dumps(res, indent=2))
    wm, wm_ref = core["with_message_read"]["update_us"], core["with_message_read"]["machine_reference_us"]
    print(f"bench estimator: core update p50 {core['update_us']['p50']:.0f} / p99 {core['update_us']['p99']:.0f} us, "
          f"with the message read p50 {wm['p50']:.0f} / p99 {wm['p99']:.0f} us (in-process); node update with the "
          f"message read p50 {node['update_us_p50']:.0f} / p99 {node['update_us_p99']:.0f} us (real time); "
          f"target p99 < {TARGET_P99_US:.0f}; {node['estimates_per_sim_second']:.0f} estimates per sim second at "
          f"{node['input_rate_hz']:.0f} Hz input; with the read, {machine.summary(wm_ref)} -> {out / 'estimator.json'}")
    return res
