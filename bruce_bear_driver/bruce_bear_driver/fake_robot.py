"""bruce-fake-robot: the MuJoCo robot behind a fake BEAR chain and a fake sensing board, so
that the whole graph runs "on hardware" (bruce-bear-driver + bruce-sensor-board) without one.

Two pseudo-terminals, linked at ``--link-dir`` as ``bear`` and ``sensors``. A 1 kHz real-time
loop: motor registers -> each motor's control law in motor space (the fake BEAR's, with its
E-stop latch, limits and watchdog: fake_bus.py) -> joint torques through the transmission ->
SimPhysics step -> present position/velocity/iq back into the registers, and one sensor frame
on the sensing-board pty. No rclpy.

Like a real robot at start-up, it hangs on its stand (``on_stand``, default): its joints held at the stand
pose by the sim's settle PD (``settle_kp``, ``settle_kd``: the stand's grip), feet on the ground, sensors
live, until the controller first commands a torque (a current goal above ``STAND_RELEASE_IQ`` on any
motor: the WBC standing up; damping commands none). Without it the robot collapsed in the driver's
start-up damping before the estimator had its first valid estimate, and could never be asked to stand.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import threading
import time
import tty
from pathlib import Path

import numpy as np

from bruce_common.params import load_node_params
from bruce_description.joint_command import MODE_DIRECT_FORCE, ActuatorCommand

from .fake_bus import FORCE_GAIN_UNITS, FakeBearChain, Faults, PtyServer, sensor_frame
from .protocol import Stat
from .transmission import Transmission

STAND_RELEASE_IQ = 0.1  # [A] a current goal above this on any motor: the controller has taken the robot


class FakeRobot:
    def __init__(self, params_dir: Path | None = None, faults: Faults | None = None, seed: int = 0,
                 sim_overrides: dict | None = None, sim=None, force_gain_unit: str = "torque",
                 on_stand: bool = True):
        if sim is None:
            from bruce_sim.config import NODE_NAME as SIM
            from bruce_sim.config import SIM_PARAMS
            from bruce_sim.physics import SimPhysics

            path = Path(params_dir) / "sim.yaml" if params_dir else None
            sim = SimPhysics(load_node_params(SIM, SIM_PARAMS, path, sim_overrides))
        self.sim = sim
        self.tx = Transmission()
        self.chain = FakeBearChain(faults=faults, seed=seed, force_gain_unit=force_gain_unit)
        self._write_state()
        self.bus = PtyServer(self.chain)
        self.s_master, self.s_slave = os.openpty()
        tty.setraw(self.s_master)
        tty.setraw(self.s_slave)
        self.sensor_port = os.ttyname(self.s_slave)
        self.seq = 0
        self.period = self.sim.params.physics_dt * self.sim.substeps
        self._stop = threading.Event()
        self.steps = 0
        self.on_stand = on_stand
        q_stand, sp = self.sim.robot.stand_joint_positions, self.sim.params
        zero, one = np.zeros_like(q_stand), np.ones_like(q_stand)
        self._stand_hold = ActuatorCommand(MODE_DIRECT_FORCE, q_stand, zero, zero, sp.settle_kp * one,
                                           sp.settle_kd * one)

    def _write_state(self) -> None:
        s = self.sim.sensors()
        b, db = self.tx.motor_position(s.q), self.tx.motor_velocity(s.dq)
        tau_m = self.tx.motor_torque(s.tau)
        for k, mid in enumerate(sorted(self.chain.motors)):
            st = self.chain.motors[mid].stat
            st[Stat.PRESENT_POSITION], st[Stat.PRESENT_VELOCITY] = float(b[k]), float(db[k])
            st[Stat.PRESENT_IQ] = float(tau_m[k] / self.tx.kt)
        return s

    def step(self) -> None:
        """One 1 ms control period of the robot."""
        chain, tx = self.chain, self.tx
        with chain.lock:
            chain.tick(self.period)
            s = self.sim.sensors()
            b, db = tx.motor_position(s.q), tx.motor_velocity(s.dq)
            tau_m = np.array([chain.torque(chain.motors[mid], b[k], db[k])
                              for k, mid in enumerate(sorted(chain.motors))])
            tau = tx.joint_torque(tau_m)
            if self.on_stand and any(abs(m.stat[Stat.GOAL_IQ]) > STAND_RELEASE_IQ for m in chain.motors.values()):
                self.on_stand = False  # the controller has taken the robot off its stand
            if self.on_stand:
                self.sim.set_command(dataclasses.replace(self._stand_hold, stamp=self.sim.time))
            else:
                self.sim.set_command(ActuatorCommand(MODE_DIRECT_FORCE, np.zeros(10), np.zeros(10), tau,
                                                     np.zeros(10), np.zeros(10), stamp=self.sim.time))
            self.sim.step()
            s = self._write_state()
        frame = sensor_frame(self.seq, int(s.time * 1e6), s.gyro, s.accel, s.contacts)
        self.seq += 1
        try:
            os.write(self.s_master, frame)
        except OSError:
            pass
        self.steps += 1

    def run(self, stop: threading.Event | None = None, duration: float | None = None) -> None:
        stop = stop or self._stop
        self.bus.start()
        period = self.period
        t_next = time.monotonic()
        t_end = None if duration is None else t_next + duration
        while not stop.is_set() and (t_end is None or time.monotonic() < t_end):
            self.step()
            t_next += period
            delay = t_next - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                t_next = time.monotonic()

    def close(self) -> None:
        self._stop.set()
        self.bus.close()
        for fd in (self.s_master, self.s_slave):
            try:
                os.close(fd)
            except OSError:
                pass


def main(argv=None) -> int:
    import signal

    ap = argparse.ArgumentParser(prog="bruce-fake-robot", description=__doc__.splitlines()[0])
    ap.add_argument("--link-dir", type=Path, default=Path("/tmp/bruce_fake_robot"))
    ap.add_argument("--params", type=Path, default=None)
    ap.add_argument("--corrupt-rate", type=float, default=0.0, help="fraction of BEAR replies with a bad checksum")
    ap.add_argument("--drop-rate", type=float, default=0.0, help="fraction of BEAR replies not sent")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-stand", action="store_true",
                    help="start off the stand: the motors' torques act from the first period (the robot collapses "
                         "in the driver's start-up damping)")
    ap.add_argument("--force-gain-unit", choices=FORCE_GAIN_UNITS, default="torque",
                    help="unit of the fake BEARs' direct-force loop output (undocumented on the real one)")
    args = ap.parse_args(argv)
    robot = FakeRobot(args.params, Faults(corrupt_rate=args.corrupt_rate, drop_rate=args.drop_rate), args.seed,
                      force_gain_unit=args.force_gain_unit, on_stand=not args.no_stand)
    args.link_dir.mkdir(parents=True, exist_ok=True)
    for name, port in (("bear", robot.bus.port), ("sensors", robot.sensor_port)):
        link = args.link_dir / name
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(port)
    print(f"bruce-fake-robot: BEAR bus {args.link_dir / 'bear'} -> {robot.bus.port}, sensing board "
          f"{args.link_dir / 'sensors'} -> {robot.sensor_port}", flush=True)
    # the fake robot is the hardware path's sim: it takes the sim's CPU (params/sim.yaml's cpu_affinity) before its
    # bus thread starts (threads inherit it), but not the sim's SCHED_FIFO: it shares that CPU with the BEAR driver
    # and the sensing board, and under SCHED_FIFO it starved them (measured: no valid state within 200 s in 1 of 2
    # runs). On the robot the hardware answers from its own chips.
    from bruce_common.ros_runtime import apply_realtime

    done = apply_realtime({**robot.sim.params, "sched_fifo_priority": 0})
    if done:
        print(f"bruce-fake-robot: real-time settings: {done}", flush=True)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        robot.run(stop)
    finally:
        robot.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
