"""Complementary-filter state estimator (paper III.C). Plain class, no rclpy.

Orientation and angular rate come from the IMU alone: the gyro is integrated
on SO(3) and corrected towards the accelerometer's gravity direction
(Mahony-style, proportional gain ``orientation_gain`` [1/s], optional
integral gain for the gyro bias, learnt only while the robot stands still; the
correction is skipped while the specific force differs from g by more than
``accel_gate``).

Base position and velocity fuse stance-leg kinematics with the IMU
acceleration: between samples the state is propagated with the world-frame
acceleration R f + g; it is then pulled towards the kinematic estimate
(stance foot assumed fixed) with gains ``velocity_gain`` and
``position_gain`` [1/s]. Each foot in contact (toe or heel switch closed,
debounced) anchors the estimate at its sole point; a foot that touches down
gets its anchor at the position where the current estimate puts it, so the
hand-over is free of jumps. With no foot in contact (flight, fall) the state
is integrated from the IMU alone.

Known limits, as the paper says: yaw is integrated gyro only and drifts;
position is only locally accurate (anchors inherit the error of the moment
they were set, and a slipping foot breaks the fixed-foot assumption).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bruce_common.params import ParamValues
from bruce_description import model as desc
from bruce_description.state import RobotStateData

from . import kernels as K

GRAVITY = desc.GRAVITY
SIDES = tuple(dict.fromkeys(side for side, _tag in desc.SWITCH_ORDER))  # the foot switches' order: ("l", "r")


@dataclass
class EstimatorSample:
    time: float
    q: np.ndarray
    dq: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    contacts: np.ndarray  # bool[4]: left toe, left heel, right toe, right heel


StateEstimate = RobotStateData  # the estimator's output is the graph's state type


def cross(a, b) -> np.ndarray:
    """3-vector cross product without np.cross's overhead."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class ComplementaryEstimator:
    def __init__(self, params: ParamValues, robot: desc.RobotModel | None = None):
        self.p = params
        self.robot = robot or desc.model_from_param(params.model_file)
        self.model = self.robot.pin_model
        self.data = self.model.createData()
        self.point_frames = {s: [self.robot.frame_id(f) for f in desc.CONTACT_FRAMES[s]] for s in SIDES}
        self.ankle_frames = {s: self.robot.frame_id(desc.ANKLE_FRAMES[s]) for s in SIDES}
        self._foot_offsets = {}  # toe and heel in the ankle frame (the same body)
        for s_, fid in self.ankle_frames.items():
            anchor = self.model.frames[fid]
            offs = []
            for pf in self.point_frames[s_]:
                fr = self.model.frames[pf]
                if fr.parentJoint != anchor.parentJoint:
                    raise RuntimeError(f"contact frame {fr.name} is not on the {s_} ankle's body")
                offs.append((anchor.placement.inverse() * fr.placement).translation)
            self._foot_offsets[s_] = np.array(offs)
        self._q = pin.neutral(self.model)  # base at the identity: kinematics in the base frame
        self._v = np.zeros(self.model.nv)
        self._v_ang = np.zeros(self.model.nv)  # the joints' and the base's angular velocity: for the momentum
        self._L_b = np.zeros(3)  # centroidal angular momentum in the base frame
        self._omega_body = np.zeros(3)  # the base's angular velocity in its frame (the attitude update's)
        self.mass = self.robot.total_mass
        self._pts = {side: np.zeros((3, 3)) for side in SIDES}
        self._pts_vel = {side: np.zeros((3, 3)) for side in SIDES}
        self._nowhere = np.zeros(3)  # the anchor argument of a foot without one
        self.rejected_samples = 0
        self.repeated_samples = 0  # samples with the previous sample's stamp, skipped
        self.warm_up()
        self.reset()

    def warm_up(self) -> None:
        """Two updates on the stand pose with writable input arrays, with the IMU's read-only (the node's CDR
        reader hands out read-only views of the message; the joints are copied into the model's order) and
        with all of them read-only, so that every compiled kernel is loaded now -
        or compiled, if the on-disk cache is stale - with the argument types of the real samples, not at
        the first sample. A cold cache costs seconds, during which a running robot gets no estimate
        (measured: the real-time graph's first run after a kernel change fell while the estimator compiled
        the read-only variants). Leaves no state behind."""
        q = self.robot.stand_joint_positions
        for n_writable in (4, 2, 0):  # how many of q, dq, gyro, accel are writable
            self.reset(base_rot=np.eye(3))
            for i in range(2):
                arrays = [np.array(a, dtype=float) for a in (q, np.zeros(desc.N_JOINTS), np.zeros(3),
                                                             (0.0, 0.0, GRAVITY))]
                for a in arrays[n_writable:]:
                    a.setflags(write=False)
                self.update(EstimatorSample(0.002 * (i + 1), *arrays, np.ones(4, dtype=bool)))
        self.rejected_samples = self.repeated_samples = 0

    def reset(self, base_pos=None, base_rot=None) -> None:
        self.state = StateEstimate()
        if base_pos is not None:
            self.state.base_pos = np.asarray(base_pos, dtype=float).copy()
        if base_rot is not None:
            self.state.base_rot = np.asarray(base_rot, dtype=float).copy()
        self.gyro_bias = np.zeros(3)
        self.anchors: dict[str, np.ndarray | None] = {s: None for s in SIDES}
        self._contact_count = {s: 0 for s in SIDES}
        self._debounced = {s: -1 for s in SIDES}  # anchoring point per foot, -1 = no contact
        self._last_time: float | None = None
        self._initialised = base_rot is not None
        self._init_accel: list[np.ndarray] = []
        self.last_input_time: float | None = None
        self.slip_samples = 0  # samples whose kinematic velocity was down-weighted by the slip gate
        self.bias_learning_samples = 0  # samples in which the gyro bias was learnt (the robot standing still)
        self._v_kin_prev = np.zeros(3)  # the last kinematic base velocity ...
        self._have_v_kin = False  # ... if there is one (none across a flight phase)
        self._v_kin = np.zeros(3)
        self._acc_kin = np.zeros(3)  # low-passed world base acceleration from the leg kinematics

    # -------------------------------------------------------------------
    def update(self, s: EstimatorSample) -> StateEstimate:
        """Process one synchronized sample; returns the (possibly unchanged) estimate."""
        if not self._sample_ok(s):
            self.rejected_samples += 1
            return self.state
        if s.time == self._last_time:  # the same instant again (a paused sim republishing): nothing new
            self.repeated_samples += 1
            return self.state
        st = self.state
        dt = 0.0 if self._last_time is None else s.time - self._last_time
        if dt < 0 or dt > self.p.max_dt:
            dt = 0.0  # first sample, time jump or reset: do not integrate over it
        self._last_time = s.time
        self.last_input_time = s.time
        if not self._initialised:
            return self._initialise(s)
        self._update_orientation(s, dt)
        self._update_kinematics(s)
        self._update_contacts(s.contacts)
        self._update_translation(dt, s.accel)
        self._update_com()
        st.time = s.time
        st.q[:] = s.q
        st.dq[:] = s.dq
        st.valid, st.reason = True, ""
        return st

    def check_stale(self, now: float) -> bool:
        """Flag the estimate invalid when no input arrived for input_timeout_s."""
        if self.last_input_time is None or now - self.last_input_time > self.p.input_timeout_s:
            self.invalidate("no input yet" if self.last_input_time is None else
                            f"inputs stale for {now - self.last_input_time:.3f} s")
            return True
        return False

    def invalidate(self, reason: str) -> None:
        """Flag the estimate invalid (also used by the node's wall-clock watchdog)."""
        self.state.valid = False
        self.state.reason = reason

    def _sample_ok(self, s: EstimatorSample) -> bool:
        return (s.q.shape == (desc.N_JOINTS,) and s.dq.shape == (desc.N_JOINTS,) and s.gyro.shape == (3,)
                and s.accel.shape == (3,) and math.isfinite(s.time) and K.all_finite(s.q, s.dq, s.gyro, s.accel))

    # orientation ------------------------------------------------------------
    def _initialise(self, s: EstimatorSample) -> StateEstimate:
        """Average the specific force over init_samples quiet samples (|f| within
        init_accel_tolerance of g, gyro below init_gyro_tolerance), then set roll and
        pitch from it (yaw zero); the estimate is invalid until then. A robot that is
        moved while starting up restarts the window."""
        st = self.state
        if (abs(math.sqrt(s.accel @ s.accel) - GRAVITY) > self.p.init_accel_tolerance
                or math.sqrt(s.gyro @ s.gyro) > self.p.init_gyro_tolerance):
            self._init_accel.clear()
        else:
            self._init_accel.append(s.accel.copy())
        st.valid, st.reason, st.time = False, "initialising attitude", s.time
        if len(self._init_accel) < self.p.init_samples:
            return st
        self._init_orientation(np.mean(self._init_accel, axis=0))
        if self.p.init_height_from_feet:  # the lowest sole point defines the ground, z = 0
            self._update_kinematics(s)
            low = min(float((st.base_rot @ self._pts[side][k])[2]) for side in SIDES for k in (0, 1))
            st.base_pos[2] = -low
        self._last_time = None
        return st

    def _init_orientation(self, accel: np.ndarray) -> None:
        """Roll and pitch from gravity, yaw zero."""
        f = accel / max(np.linalg.norm(accel), 1e-9)
        roll = math.atan2(f[1], f[2])
        pitch = math.atan2(-f[0], math.hypot(f[1], f[2]))
        self.state.base_rot = pin.rpy.rpyToMatrix(roll, pitch, 0.0)
        self._initialised = True

    def _update_orientation(self, s: EstimatorSample, dt: float) -> None:
        """The attitude step (kernels.attitude_step). The gyro bias is learnt only while the robot stands still
        (both feet in contact, the gyro quiet, |f| close to g): the accelerometer is then a clean gravity
        reference. While walking the specific force carries the gait's accelerations, whose average over a
        step is not zero in the gated samples; an integrator fed with them learns a false bias (measured: the
        pitch estimate 1.9 deg off after 30 s at 0.3 m/s with learning always on, 0.3 deg with it frozen while
        walking)."""
        st, p = self.state, self.p
        omega_body, angvel = np.empty(3), np.empty(3)
        both_feet = self._debounced["l"] >= 0 and self._debounced["r"] >= 0
        st.base_rot, learnt = K.attitude_step(
            st.base_rot, s.gyro, self.gyro_bias, s.accel, self._acc_kin, p.accel_compensation_tc > 0.0,
            p.orientation_gain, p.gyro_bias_gain, both_feet, p.gyro_bias_still_rate, p.gyro_bias_still_accel,
            p.accel_gate, GRAVITY, dt, omega_body, angvel)
        self.bias_learning_samples += learnt
        self._omega_body = omega_body
        st.base_angvel = angvel

    # kinematics -------------------------------------------------------------
    def _update_kinematics(self, s: EstimatorSample) -> None:
        """Sole points and their joint-induced velocities in the base frame, and the
        CoM relative to the base: one Pinocchio pass with the base at rest at the
        identity (centerOfMass runs the first-order forward kinematics)."""
        m, d = self.model, self.data
        self._q[7:] = s.q
        self._v[6:] = s.dq
        self._com_b = pin.centerOfMass(m, d, self._q, self._v, False).copy()
        self._vcom_b = d.vcom[0].copy()
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        # per foot: rows 0 toe, 1 heel, 2 midpoint (the sole centre), from the ankle frame (one placement and
        # one velocity per foot; the points are on the same rigid body)
        for side, fid in self.ankle_frames.items():
            placement = pin.updateFramePlacement(m, d, fid)
            K.foot_points(placement.rotation, placement.translation, pin.getFrameVelocity(m, d, fid, lwa).vector,
                          self._foot_offsets[side], self._pts[side], self._pts_vel[side])
        if self.p.dcm_angular_momentum:  # last: this pass adds the base's rotation to the velocities
            self._L_b = self.angular_momentum_base(s.dq, self._omega_body)

    def angular_momentum_base(self, dq: np.ndarray, omega_body: np.ndarray) -> np.ndarray:
        """The centroidal angular momentum in the base frame [kg m^2/s] from the joint velocities and the base's
        angular velocity (its frame), at the joint positions of the last kinematics pass (the base's linear
        velocity adds none about the CoM)."""
        va = self._v_ang
        va[3:6] = omega_body
        va[6:] = dq
        return pin.computeCentroidalMomentum(self.model, self.data, self._q, va).angular.copy()

    def _update_contacts(self, contacts: np.ndarray) -> None:
        """Debounced contact per foot, and which point anchors it: the toe or the heel
        when only that switch is closed, the sole centre when both are. A new anchor
        (touchdown, or the foot rolling onto its toe or heel) is placed where the
        current estimate puts that point, so hand-overs do not jump."""
        n_on, n_off = self.p.contact_debounce_on, self.p.contact_debounce_off
        st = self.state
        for i, side in enumerate(SIDES):
            toe, heel = bool(contacts[2 * i]), bool(contacts[2 * i + 1])
            raw = 2 if (toe and heel) else 0 if toe else 1 if heel else -1  # point index, -1 = none
            if raw != self._debounced[side]:
                self._contact_count[side] += 1
                if self._contact_count[side] >= (n_on if raw >= 0 else n_off):
                    self._debounced[side] = raw
                    self._contact_count[side] = 0
                    self.anchors[side] = (st.base_pos + st.base_rot @ self._pts[side][raw]) if raw >= 0 else None
            else:
                self._contact_count[side] = 0
            st.contact[side] = self._debounced[side] >= 0

    def _update_translation(self, dt: float, accel: np.ndarray) -> None:
        """IMU propagation, then the pull towards the stance-leg kinematics (kernels.translation_step). With the
        stance points r (base frame) and their joint-induced velocities v_r, a fixed foot gives
        v_base = -R (w_b x r + v_r) and p_base = anchor - R r; with two feet in stance the mean point is used
        (both relations are linear in r, v_r, anchor). New arrays: an earlier estimate stays as it was."""
        st, p = self.state, self.p
        (left, right) = SIDES
        a_l, a_r = self.anchors[left], self.anchors[right]
        i_l = self._debounced[left] if a_l is not None else -1
        i_r = self._debounced[right] if a_r is not None else -1
        nowhere = self._nowhere
        st.base_pos, st.base_linvel, slipped, self._have_v_kin, stance, height = K.translation_step(
            st.base_pos, st.base_linvel, st.base_rot, accel, GRAVITY, dt, self._omega_body, self._pts[left],
            self._pts_vel[left], i_l, nowhere if a_l is None else a_l, self._pts[right], self._pts_vel[right], i_r,
            nowhere if a_r is None else a_r, p.velocity_gain, p.position_gain, p.slip_velocity_gate, self._acc_kin,
            self._v_kin_prev, self._have_v_kin, p.accel_compensation_tc, self._com_b, self._v_kin)
        self.slip_samples += slipped
        if stance:  # the CoM's height above the stance ground (the anchors' height), for omega
            st.com_height = max(height, p.min_com_height)

    def _update_com(self) -> None:
        """The CoM, omega and the DCM (kernels.com_dcm). With ``dcm_angular_momentum`` the DCM's velocity is the
        angular momentum about the stance point over m h, c' + (L x e_z) / (m h): it changes only by gravity's
        moment (m g (c - p)), whatever the legs do, while c' also carries the reaction to the swing leg's
        motion, which a LIPM (and the planner's prediction) does not have."""
        st = self.state
        use_L = self.p.dcm_angular_momentum
        L = st.base_rot @ self._L_b if use_L else self._L_b
        if use_L:
            st.angular_momentum = L
        st.com_pos, st.com_vel, st.omega, st.dcm = K.com_dcm(
            st.base_pos, st.base_linvel, st.base_rot, st.base_angvel, self._com_b, self._vcom_b, st.com_height,
            GRAVITY, L, use_L, self.mass)
