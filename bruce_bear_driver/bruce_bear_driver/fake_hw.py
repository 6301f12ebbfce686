"""The controllers' cores on the fake hardware, in lockstep and in one process: the BEAR
driver core talks to the fake BEAR chain over a real pseudo-terminal (pyserial, every byte
of the protocol), the sensing board's frames are parsed from a second one, and the MuJoCo
robot moves under each motor's direct-force law. `HardwareLoop` stands in for SimPhysics
inside the InprocRunner, so estimator, planner and WBC run unchanged on top of it.
"""

from __future__ import annotations

import os

import numpy as np

from bruce_common.params import load_node_params
from bruce_description import model as desc

from .config import DRIVER_PARAMS
from .config import NODE_NAME as DRIVER
from .driver import BearDriver
from .fake_bus import Faults
from .fake_robot import FakeRobot
from .protocol import BearBus
from .sensor_board import SensorFrameParser


class HardwareLoop:
    def __init__(self, sim, faults: Faults | None = None, params_dir=None, driver_overrides: dict | None = None):
        import serial

        self._sim = sim
        self.robot = FakeRobot(faults=faults, sim=sim)
        self.robot.bus.start()
        path = None if params_dir is None else f"{params_dir}/bear_driver.yaml"
        p = load_node_params(DRIVER, DRIVER_PARAMS, path, driver_overrides)
        self.port = serial.Serial(self.robot.bus.port, p.baud, timeout=min(0.0005, p.bus_timeout_s),
                                  write_timeout=p.write_timeout_s)
        self.bus = BearBus(self.port, timeout_s=p.bus_timeout_s, retries=p.bus_retries,
                           write_timeout_s=p.write_timeout_s)
        self.driver = BearDriver(self.bus, p, clock=lambda: self._sim.time)
        self.driver.startup(estop_wait_s=0.0)
        self.sensor_parser = SensorFrameParser()
        self.imu = (np.zeros(3), np.array([0.0, 0.0, desc.GRAVITY]), np.zeros(4, dtype=bool))
        self.robot.step()
        self._poll_sensors()
        self.driver.cycle()

    def __getattr__(self, name):  # everything else (model, data, ground truth, pushes) from the sim
        return getattr(self._sim, name)

    def _poll_sensors(self) -> None:
        try:
            data = os.read(self.robot.s_slave, 65536)
        except BlockingIOError:
            data = b""
        frames = self.sensor_parser.feed(data)
        if frames:
            _seq, _t, gyro, accel, contacts = frames[-1]
            self.imu = (gyro, accel, contacts)

    def sensors(self):
        from bruce_sim.physics import SensorReading

        r = self.driver.reading
        gyro, accel, contacts = self.imu
        return SensorReading(self._sim.time, r.q.copy(), r.dq.copy(), r.tau.copy(), gyro, accel, contacts)

    def set_command(self, cmd) -> None:
        self.driver.set_command(cmd, self._sim.time)

    def step(self, n_physics_steps=None) -> None:
        self.driver.cycle()  # goals out, state in (the state before this period's physics)
        self.robot.step()
        self._poll_sensors()

    def close(self) -> None:
        self.driver.shutdown()
        self.port.close()
        self.robot.close()


def attach(runner, faults: Faults | None = None, params_dir=None, driver_overrides: dict | None = None) -> HardwareLoop:
    """Put an InprocRunner's robot behind the fake bus."""
    loop = HardwareLoop(runner.sim, faults, params_dir, driver_overrides)
    os.set_blocking(loop.robot.s_slave, False)
    runner.sim = loop
    return loop
