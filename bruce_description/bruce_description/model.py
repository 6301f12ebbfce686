"""The one robot model: MuJoCo and Pinocchio built from the same MJCF.

Everything that names a joint, a frame or a limit imports it from here.

Conventions (converted here, nowhere else):

* Joint order (``JOINT_NAMES``): right leg then left leg, each hip yaw, hip
  pitch, hip roll, knee pitch, ankle pitch. It is MuJoCo's qpos[7:] order,
  Pinocchio's q[7:] order and the order of every JointState/JointCommand the
  graph publishes.
* Base orientation: MuJoCo qpos[3:7] is (w, x, y, z); Pinocchio q[3:7] is
  (x, y, z, w).
* Base velocity: MuJoCo's free joint has the linear velocity in the world
  frame and the angular velocity in the body frame; Pinocchio's FreeFlyer has
  both in the body (local) frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from . import generate as _gen

MJCF_PATH = _gen.MJCF_PATH
SIDES = ("r", "l")
JOINT_NAMES: tuple[str, ...] = tuple(f"{j}_{s}" for s in SIDES for j in _gen.LEG_JOINTS)
N_JOINTS = len(JOINT_NAMES)
# each leg's joints in JOINT_NAMES order (add 7 for Pinocchio's q / MuJoCo's qpos, 6 for v / qvel)
LEG_JOINTS = {s: slice(k * len(_gen.LEG_JOINTS), (k + 1) * len(_gen.LEG_JOINTS)) for k, s in enumerate(SIDES)}
TORQUE_LIMIT = _gen.TORQUE_LIMIT
GRAVITY = _gen.GRAVITY  # m/s^2, the MJCF's gravity (MuJoCo and Pinocchio)
# Contact points (sole level) and other frames, per side.
CONTACT_FRAMES = {s: (f"toe_{s}", f"heel_{s}") for s in SIDES}
ANKLE_FRAMES = {s: f"ankle_{s}" for s in SIDES}
SOLE_FRAMES = {s: f"sole_{s}" for s in SIDES}
FOOT_BODIES = {s: f"ankle_pitch_link_{s}" for s in SIDES}
IMU_SITE = "imu"
BASE_BODY = "base_link"
TOUCH_SENSORS = {(s, tag): f"{tag}_{s}" for s in SIDES for tag in ("toe", "heel")}
SWITCH_ORDER = (("l", "toe"), ("l", "heel"), ("r", "toe"), ("r", "heel"))  # the foot-switch vector's order


def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.array([q[1], q[2], q[3], q[0]])


def quat_xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    return np.array([q[3], q[0], q[1], q[2]])


def quat_to_matrix_wxyz(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def mj_to_pin_q(qpos: np.ndarray) -> np.ndarray:
    q = np.array(qpos, dtype=float)
    q[3:7] = quat_wxyz_to_xyzw(qpos[3:7])
    return q


def pin_to_mj_q(q: np.ndarray) -> np.ndarray:
    qpos = np.array(q, dtype=float)
    qpos[3:7] = quat_xyzw_to_wxyz(q[3:7])
    return qpos


def mj_to_pin_v(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """MuJoCo free-joint velocity (world linear, body angular) -> Pinocchio (body, body)."""
    v = np.array(qvel, dtype=float)
    rot = quat_to_matrix_wxyz(qpos[3:7])
    v[0:3] = rot.T @ qvel[0:3]
    return v


def pin_to_mj_v(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    qvel = np.array(v, dtype=float)
    rot = quat_to_matrix_wxyz(quat_xyzw_to_wxyz(q[3:7]))
    qvel[0:3] = rot @ v[0:3]
    return qvel


@dataclass(frozen=True)
class JointLimits:
    lower: np.ndarray
    upper: np.ndarray
    effort: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, TORQUE_LIMIT))


class RobotModel:
    """Loads the MJCF once and hands out MuJoCo and Pinocchio models built from it."""

    def __init__(self, mjcf_path: str | Path = MJCF_PATH):
        self.mjcf_path = Path(mjcf_path)
        if not self.mjcf_path.exists():
            raise FileNotFoundError(f"robot model not found: {self.mjcf_path}")

    # MuJoCo ------------------------------------------------------------
    def mj_spec(self):
        import mujoco

        return mujoco.MjSpec.from_file(str(self.mjcf_path))

    def mj_model(self):
        import mujoco

        return mujoco.MjModel.from_xml_path(str(self.mjcf_path))

    # Pinocchio ---------------------------------------------------------
    @cached_property
    def pin_model(self):
        import pinocchio as pin

        model = pin.buildModelFromMJCF(str(self.mjcf_path))
        names = tuple(model.names[i] for i in range(2, model.njoints))
        if names != JOINT_NAMES:
            raise RuntimeError(f"Pinocchio joint order {names} != {JOINT_NAMES}")
        return model

    def pin_data(self):
        return self.pin_model.createData()

    def frame_id(self, name: str) -> int:
        model = self.pin_model
        if not model.existFrame(name):
            raise KeyError(f"no frame named {name!r} in {self.mjcf_path.name}")
        return model.getFrameId(name)

    # Facts -------------------------------------------------------------
    @cached_property
    def limits(self) -> JointLimits:
        model = self.pin_model
        return JointLimits(lower=np.array(model.lowerPositionLimit[7:]),
                           upper=np.array(model.upperPositionLimit[7:]))

    @cached_property
    def stand_qpos(self) -> np.ndarray:
        """MuJoCo qpos of the ``stand`` keyframe (base on the ground, knees bent)."""
        m = self.mj_model()
        return np.array(m.key("stand").qpos)

    @property
    def stand_joint_positions(self) -> np.ndarray:
        return self.stand_qpos[7:].copy()

    @cached_property
    def total_mass(self) -> float:
        import pinocchio as pin

        return float(pin.computeTotalMass(self.pin_model))


_DEFAULT: RobotModel | None = None


def model_from_param(model_file: str) -> RobotModel:
    """A controller's model: the nominal one ('' ) or another MJCF of the same robot (e.g. the
    identified model written by `bruce sysid`); the joint order is checked on load."""
    if not model_file:
        return default_model()
    robot = RobotModel(model_file)
    _ = robot.pin_model  # checks the joint order
    return robot


def default_model() -> RobotModel:
    """The project's robot model (loaded once per process)."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = RobotModel()
    return _DEFAULT


def foot_yaw(toe: np.ndarray, heel: np.ndarray) -> float:
    """The yaw [rad] a foot faces: the direction from its heel contact point to its toe contact point."""
    return math.atan2(float(toe[1]) - float(heel[1]), float(toe[0]) - float(heel[0]))


def sole_pivot(sole: np.ndarray, heading: float, offset: float) -> np.ndarray:
    """The LIPM's pivot of a foot: ``offset`` behind the sole centre ``sole`` (3,) along ``heading`` [rad], the
    yaw the foot faces (foot_yaw): the pivot stays on the foot while the body turns over it."""
    p = np.array(sole, dtype=float)
    p[0] -= offset * math.cos(heading)
    p[1] -= offset * math.sin(heading)
    return p
