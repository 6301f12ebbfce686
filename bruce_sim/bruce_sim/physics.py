"""MuJoCo physics of BRUCE with BEAR-like actuation and the robot's sensors.

Plain class, numpy in and out, no rclpy: the sim node, the in-process runner
and the tests drive the same object.

* Actuation at the physics rate: the latest command's direct-force law
  (joint PD + feed-forward, saturated at the torque limit) or damping, with
  the BEAR's command watchdog on simulated time.
* Sensors: encoders (q, dq), IMU (gyro, accelerometer) at the torso site (by default the mean
  over the control period's physics steps, as a decimating IMU reports it),
  boolean foot switches at toe and heel (touch force over a threshold), each
  with optional noise, bias and quantisation. MuJoCo computes the IMU and
  touch sensors at the start of a step, so they lag the encoders by one
  physics step (0.5 ms).
* Ground truth (base pose and twist, CoM) for evaluation only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from bruce_common.params import ParamValues
from bruce_description import model as desc
from bruce_description.joint_command import (
    MODE_DAMPING,
    MODE_DIRECT_FORCE,
    ActuatorCommand,
    CommandWatchdog,
)

from .terrain import build_scene


@dataclass
class SensorReading:
    time: float  # [s] simulated
    q: np.ndarray  # [rad], JOINT_NAMES order
    dq: np.ndarray  # [rad/s]
    tau: np.ndarray  # applied joint torque [N m] (what a BEAR reports from iq)
    gyro: np.ndarray  # [rad/s], IMU frame (= torso frame)
    accel: np.ndarray  # [m/s^2], specific force, IMU frame
    contacts: np.ndarray  # bool[4]: left toe, left heel, right toe, right heel


@dataclass
class GroundTruth:
    time: float
    base_pos: np.ndarray  # world [m]
    base_quat_wxyz: np.ndarray
    base_linvel: np.ndarray  # world [m/s]
    base_angvel: np.ndarray  # world [rad/s]
    com_pos: np.ndarray  # world [m]
    com_vel: np.ndarray  # world [m/s]


_DAMPING = ActuatorCommand(mode=MODE_DAMPING)


class SimPhysics:
    def __init__(self, params: ParamValues, robot: desc.RobotModel | None = None):
        self.params = params
        self.robot = robot or desc.model_from_param(params.model_file)
        spec = self.robot.mj_spec()
        spec.option.timestep = params.physics_dt
        self.free_bodies = build_scene(spec, params)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._apply_model_params()
        base_joint = m.joint("floating_base")
        if base_joint.qposadr[0] != 0 or base_joint.dofadr[0] != 0:
            raise RuntimeError("the robot's floating base must be the first joint")
        self.qadr = np.array([m.joint(n).qposadr[0] for n in desc.JOINT_NAMES])
        self.vadr = np.array([m.joint(n).dofadr[0] for n in desc.JOINT_NAMES])
        if not (np.all(np.diff(self.qadr) == 1) and np.all(np.diff(self.vadr) == 1)):
            raise RuntimeError("leg joints must be contiguous in qpos/qvel")
        self._q = slice(int(self.qadr[0]), int(self.qadr[-1]) + 1)
        self._v = slice(int(self.vadr[0]), int(self.vadr[-1]) + 1)
        self.actuator_ids = np.array([m.actuator(n).id for n in desc.JOINT_NAMES])
        if not np.all(self.actuator_ids == np.arange(desc.N_JOINTS)):
            raise RuntimeError("actuators must follow the joint order")
        self._gyro = self._sensor_slice("imu_gyro")
        self._accel = self._sensor_slice("imu_accel")
        self._touch = [m.sensor(desc.TOUCH_SENSORS[(s, tag)]).adr[0] for s, tag in desc.SWITCH_ORDER]
        self.base_body = m.body(desc.BASE_BODY).id
        # Views into MuJoCo's buffers (valid for the life of self.data; mj_resetData writes in place).
        d = self.data
        self._qpos_legs, self._qvel_legs = d.qpos[self._q], d.qvel[self._v]
        self._gyro_view, self._accel_view = d.sensordata[self._gyro], d.sensordata[self._accel]
        self._touch_view = d.sensordata[self._touch[0]:self._touch[-1] + 1]
        if list(self._touch) != list(range(self._touch[0], self._touch[0] + 4)):
            raise RuntimeError("touch sensors must be contiguous in sensordata")
        self.substeps = max(1, round(1.0 / (params.control_rate_hz * params.physics_dt)))
        self.control_period = self.substeps * params.physics_dt
        self.rng = np.random.default_rng(params.seed)
        self.watchdog = CommandWatchdog(params.command_timeout_s)
        self.command = _DAMPING
        self._loaded: ActuatorCommand | None = None
        self.tau = np.zeros(desc.N_JOINTS)
        self._push: tuple[int, np.ndarray, np.ndarray, float] | None = None  # body, force, point, t_end
        self.gyro_bias = np.zeros(3)
        self.accel_bias = np.zeros(3)
        self._imu_sum = (np.zeros(3), np.zeros(3))
        self._imu_mean_valid = False
        self.reset()

    def _sensor_slice(self, name: str) -> slice:
        s = self.model.sensor(name)
        return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

    def _apply_model_params(self) -> None:
        m, p = self.model, self.params
        robot_bodies = [m.body(n).id for n in [desc.BASE_BODY] + [
            f"{j}_link_{s}" for s in desc.SIDES for j in
            ("hip_yaw", "hip_pitch", "hip_roll", "knee_pitch", "ankle_pitch")]]
        scale = p.mass_scale
        if scale != 1.0:
            m.body_mass[robot_bodies] *= scale
            m.body_inertia[robot_bodies] *= scale
        m.dof_damping[6:6 + desc.N_JOINTS] = p.joint_damping
        mujoco.mj_setConst(m, self.data)

    # state ----------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, qpos: np.ndarray | None = None) -> None:
        """Back to the standing keyframe, settled for ``settle_time_s`` under a joint PD
        hold (time then restarts at 0), commands cleared."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[0:desc.N_JOINTS + 7] = self.robot.stand_qpos if qpos is None else qpos
        for name in self.free_bodies:  # terrain bodies keep their compiled pose
            j = m.body(name).jntadr[0]
            adr = m.jnt_qposadr[j]
            d.qpos[adr:adr + 7] = m.qpos0[adr:adr + 7]
        mujoco.mj_forward(m, d)
        self._push = None
        d.xfrc_applied[:] = 0.0
        p = self.params
        if p.settle_time_s > 0:
            n = desc.N_JOINTS
            settle = ActuatorCommand(MODE_DIRECT_FORCE, self.robot.stand_joint_positions, np.zeros(n), np.zeros(n),
                                     np.full(n, p.settle_kp), np.full(n, p.settle_kd))
            self._load_actuators(settle)
            mujoco.mj_step(m, d, max(1, round(p.settle_time_s / p.physics_dt)))
            d.time = 0.0
            mujoco.mj_forward(m, d)
        self.command = _DAMPING
        self._loaded = None
        self._imu_mean_valid = False  # until the first period after the reset: the instantaneous sample
        self.watchdog = CommandWatchdog(p.command_timeout_s)
        if self.params.sensor_noise:
            self.gyro_bias = self.rng.normal(0.0, self.params.gyro_bias_std, 3)
            self.accel_bias = self.rng.normal(0.0, self.params.accel_bias_std, 3)

    def set_command(self, cmd: ActuatorCommand) -> None:
        """Latest valid command; feeds the watchdog at the current sim time."""
        self.command = cmd
        self._loaded = None  # re-load the actuators even if the same object was mutated
        self.watchdog.feed(self.time)

    @property
    def damping_active(self) -> bool:
        return self.watchdog.stale(self.time) or self.command.mode == MODE_DAMPING

    def apply_push(self, force, duration: float, body: str = desc.BASE_BODY, point=(0.0, 0.0, 0.0)) -> None:
        """Constant world-frame force at a point (body frame) for ``duration`` s of sim time."""
        force = np.asarray(force, dtype=float)
        if force.shape != (3,) or not np.all(np.isfinite(force)):
            raise ValueError("force must be 3 finite numbers")
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError("duration must be positive")
        try:
            body_id = self.model.body(body or desc.BASE_BODY).id
        except KeyError as exc:
            raise ValueError(f"no body named {body!r}") from exc
        self._push = (body_id, force, np.asarray(point, dtype=float), self.time + duration)

    # stepping ---------------------------------------------------------------
    def _load_actuators(self, cmd: ActuatorCommand) -> None:
        """Write the command into the affine actuators: force = ctrl - kp q - kd dq with
        ctrl = kp q_ref + kd dq_ref + tau_ff, clamped by MuJoCo to the torque limit. MuJoCo
        evaluates it at every physics step (the BEAR's inner loop), and implicitfast
        integrates the -kd dq part implicitly."""
        m, d = self.model, self.data
        n = desc.N_JOINTS
        if cmd.mode == MODE_DAMPING:
            d.ctrl[:n] = 0.0
            m.actuator_biasprm[:n, 1] = 0.0
            m.actuator_biasprm[:n, 2] = -self.params.damping_kd
        else:
            d.ctrl[:n] = cmd.kp * cmd.q_ref + cmd.kd * cmd.dq_ref + cmd.tau_ff
            m.actuator_biasprm[:n, 1] = -cmd.kp
            m.actuator_biasprm[:n, 2] = -cmd.kd
        self._loaded = cmd

    def step(self, n_physics_steps: int | None = None) -> None:
        """Advance one control period (or ``n_physics_steps`` physics steps). The
        watchdog is checked once per call: damping starts within one control
        period of the timeout."""
        m, d = self.model, self.data
        n = self.substeps if n_physics_steps is None else n_physics_steps
        cmd = _DAMPING if self.watchdog.stale(d.time) else self.command
        if cmd is not self._loaded:
            self._load_actuators(cmd)
        average = self.params.imu_average
        if self._push is None and not average:
            mujoco.mj_step(m, d, n)
        else:
            gyro, accel = self._imu_sum
            gyro[:] = 0.0
            accel[:] = 0.0
            for _ in range(n):
                if self._push is not None:
                    self._apply_push_force()
                mujoco.mj_step(m, d)
                gyro += self._gyro_view
                accel += self._accel_view
            if average:
                gyro /= n
                accel /= n
                self._imu_mean_valid = True
        self.tau[:] = d.actuator_force[:desc.N_JOINTS]

    def _apply_push_force(self) -> None:
        d = self.data
        body_id, force, point, t_end = self._push
        if d.time >= t_end:
            d.xfrc_applied[body_id] = 0.0
            self._push = None
            return
        p_world = d.xpos[body_id] + d.xmat[body_id].reshape(3, 3) @ point
        r = p_world - d.xipos[body_id]
        d.xfrc_applied[body_id, 0:3] = force
        d.xfrc_applied[body_id, 3:6] = (r[1] * force[2] - r[2] * force[1],
                                        r[2] * force[0] - r[0] * force[2],
                                        r[0] * force[1] - r[1] * force[0])

    @property
    def push_active(self) -> bool:
        return self._push is not None

    # outputs ----------------------------------------------------------------
    def sensors(self) -> SensorReading:
        p = self.params
        q = self._qpos_legs.copy()
        dq = self._qvel_legs.copy()
        if self._imu_mean_valid:  # the mean over the last control period (a decimating IMU)
            gyro, accel = self._imu_sum[0].copy(), self._imu_sum[1].copy()
        else:
            gyro = self._gyro_view.copy()
            accel = self._accel_view.copy()
        contacts = self._touch_view > p.contact_force_threshold
        if p.sensor_noise:
            rng = self.rng
            q += rng.normal(0.0, p.encoder_noise_std, q.shape)
            if p.encoder_resolution > 0:
                q = np.round(q / p.encoder_resolution) * p.encoder_resolution
            dq += rng.normal(0.0, p.velocity_noise_std, dq.shape)
            gyro += self.gyro_bias + rng.normal(0.0, p.gyro_noise_std, 3)
            accel += self.accel_bias + rng.normal(0.0, p.accel_noise_std, 3)
        return SensorReading(self.time, q, dq, self.tau.copy(), gyro, accel, contacts)

    def ground_truth(self) -> GroundTruth:
        m, d = self.model, self.data
        mujoco.mj_subtreeVel(m, d)
        rot = d.xmat[self.base_body].reshape(3, 3)
        return GroundTruth(
            time=self.time,
            base_pos=d.qpos[0:3].copy(),
            base_quat_wxyz=d.qpos[3:7].copy(),
            base_linvel=d.qvel[0:3].copy(),
            base_angvel=rot @ d.qvel[3:6],
            com_pos=d.subtree_com[self.base_body].copy(),
            com_vel=d.subtree_linvel[self.base_body].copy(),
        )

    def terrain_moved(self) -> float:
        """Sum over the loose terrain bodies (sliding boards) of how far each has slid
        horizontally from its compiled pose [m] (0 on fixed terrain)."""
        m, d = self.model, self.data
        total = 0.0
        for name in self.free_bodies:
            adr = m.jnt_qposadr[m.body(name).jntadr[0]]
            total += math.hypot(d.qpos[adr] - m.qpos0[adr], d.qpos[adr + 1] - m.qpos0[adr + 1])
        return total

    def torso_tilt(self) -> float:
        """Angle between the torso z axis and the world z axis [rad]."""
        zz = self.data.xmat[self.base_body][8]
        return math.acos(max(-1.0, min(1.0, zz)))
