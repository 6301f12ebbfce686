"""The robot's estimated state as plain data, and its conversion to and from bruce_msgs/RobotState.

The estimator produces a :class:`RobotStateData`; the planner and the whole-body controller consume
one, whether it comes from the estimator core in the same process (the in-process runner) or from a
/robot_state message (the nodes). No rclpy import: the message conversions take the message object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .model import GRAVITY, N_JOINTS

DEFAULT_COM_HEIGHT = 0.37  # [m], until the estimator has measured one
QUAT_NORM_TOL = 1e-3  # a message's orientation with |q|^2 further from 1 is not a rotation: the state is invalid


@dataclass
class RobotStateData:
    time: float = 0.0
    valid: bool = False
    reason: str = "no sample yet"
    base_pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_rot: np.ndarray = field(default_factory=lambda: np.eye(3))  # world <- base
    base_linvel: np.ndarray = field(default_factory=lambda: np.zeros(3))  # world
    base_angvel: np.ndarray = field(default_factory=lambda: np.zeros(3))  # world
    q: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))
    dq: np.ndarray = field(default_factory=lambda: np.zeros(N_JOINTS))
    contact: dict = field(default_factory=lambda: {"l": False, "r": False})
    com_pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    com_vel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    dcm: np.ndarray = field(default_factory=lambda: np.zeros(2))
    angular_momentum: np.ndarray = field(default_factory=lambda: np.zeros(3))  # about the CoM, world [kg m^2/s]
    omega: float = math.sqrt(GRAVITY / DEFAULT_COM_HEIGHT)
    com_height: float = DEFAULT_COM_HEIGHT

    @property
    def base_quat_wxyz(self) -> np.ndarray:
        return matrix_to_quat_wxyz(self.base_rot)

    @property
    def heading(self) -> float:
        """Yaw of the torso's x axis in the world frame [rad]."""
        r = self.base_rot
        return math.atan2(float(r[1, 0]), float(r[0, 0]))

    @property
    def tilt(self) -> float:
        """Angle between the torso's z axis and the world's [rad]."""
        return math.acos(max(-1.0, min(1.0, float(self.base_rot[2, 2]))))


_FASTMATH = []  # bruce_common.fastmath, imported at the first use: numba stays out of this module's light users


def _fastmath():
    if not _FASTMATH:
        from bruce_common import fastmath

        _FASTMATH.append(fastmath)
    return _FASTMATH[0]


def matrix_to_quat_wxyz(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method), w >= 0: bruce_common.fastmath's
    compiled one, which the WBC's configuration uses too."""
    return _fastmath().quat_wxyz(np.ascontiguousarray(r, dtype=float))


def quat_wxyz_to_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation matrix of a quaternion (normalised here: a message's may be off by rounding)."""
    n = w * w + x * x + y * y + z * z
    s = 2.0 / n if n > 0.0 else 0.0
    return np.array([
        [1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
        [s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x)],
        [s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y)],
    ])


def stamp_seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def well_formed(s) -> bool:
    """A state estimate its consumers can act on: every array of the model's size, no NaN or inf. The planner and
    the controller treat an estimate marked valid that is not as invalid (a broken estimator, a foreign
    /robot_state publisher). About 2 us: the controller runs it every tick."""
    try:
        sized = (s.base_pos.shape == (3,) and s.base_rot.shape == (3, 3) and s.base_linvel.shape == (3,)
                 and s.base_angvel.shape == (3,) and s.q.shape == (N_JOINTS,) and s.dq.shape == (N_JOINTS,)
                 and s.com_pos.shape == (3,) and s.com_vel.shape == (3,) and s.dcm.shape == (2,))
    except AttributeError:  # not an array
        return False
    return (sized and math.isfinite(s.time) and math.isfinite(s.omega) and math.isfinite(s.com_height)
            and _fastmath().state_finite(s.base_pos, s.base_rot, s.base_linvel, s.base_angvel, s.q, s.dq, s.com_pos,
                                         s.com_vel, s.dcm))


def state_from_msg(msg, out: RobotStateData | None = None) -> RobotStateData:
    """A bruce_msgs/RobotState as RobotStateData (written into ``out`` when given)."""
    s = out if out is not None else RobotStateData()
    s.time = stamp_seconds(msg.header.stamp)
    s.valid, s.reason = bool(msg.valid), msg.reason
    p, o = msg.base_pose.position, msg.base_pose.orientation
    s.base_pos = np.array((p.x, p.y, p.z))
    s.base_rot = quat_wxyz_to_matrix(o.w, o.x, o.y, o.z)
    norm2 = o.w * o.w + o.x * o.x + o.y * o.y + o.z * o.z
    if s.valid and not abs(norm2 - 1.0) < QUAT_NORM_TOL:  # (NaN fails the test too)
        s.valid, s.reason = False, f"base orientation not a unit quaternion (|q|^2 = {norm2:.3g})"
    lv, av = msg.base_twist.linear, msg.base_twist.angular
    s.base_linvel = np.array((lv.x, lv.y, lv.z))
    s.base_angvel = np.array((av.x, av.y, av.z))
    s.q = np.array(msg.q, dtype=float)
    s.dq = np.array(msg.dq, dtype=float)
    s.contact = {"l": bool(msg.left_contact), "r": bool(msg.right_contact)}
    c, cv = msg.com_position, msg.com_velocity
    s.com_pos = np.array((c.x, c.y, c.z))
    s.com_vel = np.array((cv.x, cv.y, cv.z))
    s.dcm = np.array((msg.dcm.x, msg.dcm.y))
    s.com_height = float(msg.dcm.z)
    s.omega = float(msg.omega)
    return s


def state_to_msg(s: RobotStateData, msg) -> None:
    """Fill a bruce_msgs/RobotState from RobotStateData (the header stamp is the caller's)."""
    msg.valid, msg.reason = bool(s.valid), s.reason
    p, o = msg.base_pose.position, msg.base_pose.orientation
    p.x, p.y, p.z = float(s.base_pos[0]), float(s.base_pos[1]), float(s.base_pos[2])
    o.w, o.x, o.y, o.z = s.base_quat_wxyz.tolist()
    lv, av = msg.base_twist.linear, msg.base_twist.angular
    lv.x, lv.y, lv.z = s.base_linvel.tolist()
    av.x, av.y, av.z = s.base_angvel.tolist()
    msg.q, msg.dq = s.q.tolist(), s.dq.tolist()
    msg.left_contact, msg.right_contact = bool(s.contact["l"]), bool(s.contact["r"])
    c, cv = msg.com_position, msg.com_velocity
    c.x, c.y, c.z = s.com_pos.tolist()
    cv.x, cv.y, cv.z = s.com_vel.tolist()
    msg.dcm.x, msg.dcm.y = float(s.dcm[0]), float(s.dcm[1])
    msg.dcm.z = float(s.com_height)
    msg.omega = float(s.omega)
