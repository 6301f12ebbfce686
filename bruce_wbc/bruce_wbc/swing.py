"""Swing-foot (ankle) trajectories (paper V-E, eq. 14). No rclpy.

Horizontal: a quintic from the current reference state (position, velocity,
acceleration) to the planned foothold at the adapted step end T*, with zero
velocity and acceleration there; regenerated whenever the foothold or T*
changes, so the reference stays continuous up to acceleration.
Vertical: a quintic up to a fixed apex height at a fixed time, then a quintic
down to the landing height (the stance foot's height plus a small offset
below it), reached at T* with a downward landing speed, regenerated the same way;
if contact is late the reference keeps descending, speeding up from the landing speed
at a bounded acceleration to a constant speed, until the foot's
contact sensor reports the ground (``touch``), then holds the height it touched at: a
touchdown that the planner has not acknowledged yet (a late or stalled plan) must not
press the foot on into the ground, which lifts the robot on its stance leg. The landing
speed is what makes the touchdown come at T*: a descent that ends at rest creeps over
its last millimetres (its last 6 mm take 40 ms at BRUCE's step), so a ground a few
millimetres higher than estimated (a 0.9 deg roll error over a 0.25 m wide step is
4 mm) brings the contact that much earlier than the planner's T*, and the DCM at
the touchdown has not diverged as far as the plan assumed (docs/gait.md).

Yaw: a quintic from the foot's yaw at lift-off (at rest) to the landing yaw at T*, at rest there,
regenerated the same way (``update_plan``'s ``target_yaw``), so that the foot's yaw, its rate and its
acceleration are one consistent reference for the QP's swing orientation task and the leg IK. A reference
held at the turning heading instead starts a swing 0.11 rad away from the foot (turning at 0.5 rad/s) and
asks no rate: its damping then brakes the turning foot, and the leg's joint PD, which the QP does not
know, pulls it on (docs/gait.md, session 14).

Evaluated every control tick: the per-axis polynomials are tuples of Python
floats (a numpy call on 2-vectors costs more than the arithmetic).
"""

from __future__ import annotations

import math

import numpy as np

MIN_DURATION_S = 1e-4  # a quintic over a shorter interval is numerically meaningless
MIN_REMAINING_S = 1e-3  # time left to the landing when regenerating at or past the planned step end


def _quintic1(p0: float, v0: float, a0: float, p1: float, v1: float, a1: float, T: float) -> tuple:
    T = max(T, MIN_DURATION_S)
    T2 = T * T
    T3 = T2 * T
    c2 = 0.5 * a0
    d = p1 - (p0 + v0 * T + c2 * T2)
    e = v1 - (v0 + 2.0 * c2 * T)
    f = a1 - 2.0 * c2
    c3 = (10.0 * d - 4.0 * e * T + 0.5 * f * T2) / T3
    c4 = (-15.0 * d + 7.0 * e * T - f * T2) / (T3 * T)
    c5 = (6.0 * d - 3.0 * e * T + 0.5 * f * T2) / (T3 * T2)
    return (p0, v0, c2, c3, c4, c5)


def _eval1(c: tuple, t: float) -> tuple:
    c0, c1, c2, c3, c4, c5 = c
    p = c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5))))
    v = c1 + t * (2.0 * c2 + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5)))
    a = 2.0 * c2 + t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5))
    return p, v, a


def quintic(p0, v0, a0, p1, v1, a1, T):
    """Coefficients c (6, ...) of p(t) = sum c_i t^i meeting the boundary conditions (any shape)."""
    args = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (p0, v0, a0, p1, v1, a1)))
    flat = [a.ravel() for a in args]
    cols = [_quintic1(*(float(f[i]) for f in flat), float(T)) for i in range(flat[0].size)]
    return np.array(cols, dtype=float).T.reshape((6,) + args[0].shape)


def eval_quintic(c, t):
    """(p, v, a) of the quintic with coefficients c (6, ...) at t."""
    c = np.asarray(c, dtype=float)
    t = float(t)
    p = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))))
    v = c[1] + t * (2 * c[2] + t * (3 * c[3] + t * (4 * c[4] + t * 5 * c[5])))
    a = 2 * c[2] + t * (6 * c[3] + t * (12 * c[4] + t * 20 * c[5]))
    return p, v, a


class SwingTrajectory:
    def __init__(self, apex_height: float, apex_time: float, landing_offset: float, late_descent_speed: float,
                 landing_speed: float = 0.0, late_descent_accel: float = 0.0):
        self.apex_height = apex_height
        self.apex_time = apex_time
        self.landing_offset = landing_offset
        self.landing_speed = landing_speed  # downward speed at the landing height at T* [m/s]
        self.late_descent_speed = max(late_descent_speed, landing_speed)  # past T*: no slower than it arrived
        # past T* the descent speeds up from the landing speed to late_descent_speed at this acceleration (0 = at
        # once): a contact a few ms late meets the ground at about the landing speed, a step down a faster foot
        self.late_descent_accel = late_descent_accel
        dv = self.late_descent_speed - landing_speed
        self._t_ramp = dv / late_descent_accel if late_descent_accel > 0.0 else 0.0
        self._z_ramp = landing_speed * self._t_ramp + 0.5 * late_descent_accel * self._t_ramp ** 2
        self.active = False

    def start(self, t_start: float, p: np.ndarray, v: np.ndarray | None = None, yaw: float | None = None) -> None:
        """A new swing from the lift-off state of the ankle (and the foot's yaw, at rest: None = no yaw channel)."""
        self.t_start = float(t_start)
        self._yaw = None  # (t0, coefficients, t_end)
        self.yaw_state = None if yaw is None else (float(yaw), 0.0, 0.0)
        self.target_yaw = None
        self.ground = float(p[2])
        self._xy = None  # (t0, coefficients x, coefficients y)
        self._z = None  # (t0, coefficients, "up" | "down")
        self.target = None  # (x, y, z) of the landing
        self.t_end = None
        self.touched_z = None  # the ankle height where a late contact was sensed
        v = (0.0, 0.0, 0.0) if v is None else v
        self.state = ((float(p[0]), float(p[1]), float(p[2])), (float(v[0]), float(v[1]), float(v[2])),
                      (0.0, 0.0, 0.0))
        self.active = True

    def update_plan(self, t: float, target_xy, t_end: float, landing_z: float, target_yaw: float | None = None) -> None:
        """Regenerate from the current reference state when the foothold or T* changed (the yaw: when the landing
        yaw or T* changed; it is taken within half a turn of the current yaw reference)."""
        if target_yaw is not None and self.yaw_state is not None:
            self._update_yaw(t, float(target_yaw), float(t_end))
        tx, ty, tz = float(target_xy[0]), float(target_xy[1]), float(landing_z) + self.landing_offset
        old = self.target
        if old is not None and abs(t_end - self.t_end) < 1e-6 and abs(tx - old[0]) <= 1e-6 \
                and abs(ty - old[1]) <= 1e-6 and abs(tz - old[2]) <= 1e-6:
            return
        p, v, a = self._evaluate(t) if self._xy is not None else self.state
        remaining = max(t_end - t, MIN_REMAINING_S)
        self._xy = (t, _quintic1(p[0], v[0], a[0], tx, 0.0, 0.0, remaining),
                    _quintic1(p[1], v[1], a[1], ty, 0.0, 0.0, remaining))
        tau = t - self.t_start
        if tau < self.apex_time:
            self._z = (t, _quintic1(p[2], v[2], a[2], self.ground + self.apex_height, 0.0, 0.0,
                                    self.apex_time - tau), "up")
        else:
            self._z = (t, _quintic1(p[2], v[2], a[2], tz, -self.landing_speed, 0.0, remaining), "down")
        self.target, self.t_end = (tx, ty, tz), float(t_end)

    def _update_yaw(self, t: float, target: float, t_end: float) -> None:
        old, t_old = self.target_yaw, (self.t_end if self.target is not None else None)
        y, r, a = self.evaluate_yaw(t) if self._yaw is not None else self.yaw_state
        target = y + math.remainder(target - y, math.tau)
        if old is not None and abs(target - old) <= 1e-6 and t_old is not None and abs(t_end - t_old) < 1e-6:
            return
        self._yaw = (t, _quintic1(y, r, a, target, 0.0, 0.0, max(t_end - t, MIN_REMAINING_S)), t_end)
        self.target_yaw = target

    def evaluate_yaw(self, t: float) -> tuple | None:
        """(yaw, yaw rate, yaw acceleration) of the foot's reference at time t; None without a yaw channel."""
        if self._yaw is None:
            return self.yaw_state
        t0, c, t_end = self._yaw
        if t > t_end:
            return self.target_yaw, 0.0, 0.0
        return _eval1(c, t - t0)

    def _evaluate(self, t: float) -> tuple:
        t0, cx, cy = self._xy
        if t <= self.t_end:
            px, vx, ax = _eval1(cx, t - t0)
            py, vy, ay = _eval1(cy, t - t0)
        else:
            px, py = self.target[0], self.target[1]
            vx = vy = ax = ay = 0.0
        tz, cz, phase = self._z
        if phase == "up" and t - self.t_start >= self.apex_time:  # the apex is passed: plan the descent from it
            t_apex = self.t_start + self.apex_time
            pz, vz, az = _eval1(cz, t_apex - tz)
            self._z = (t_apex, _quintic1(pz, vz, az, self.target[2], -self.landing_speed, 0.0,
                                         max(self.t_end - t_apex, MIN_REMAINING_S)), "down")
            tz, cz, phase = self._z
        if t <= self.t_end or phase == "up":
            pz, vz, az = _eval1(cz, t - tz)
        else:  # late contact: keep descending until the foot touches, then hold
            tau = t - self.t_end
            if tau < self._t_ramp:
                pz = self.target[2] - (self.landing_speed + 0.5 * self.late_descent_accel * tau) * tau
                vz, az = -(self.landing_speed + self.late_descent_accel * tau), -self.late_descent_accel
            else:
                pz = self.target[2] - self._z_ramp - self.late_descent_speed * (tau - self._t_ramp)
                vz, az = -self.late_descent_speed, 0.0
            if self.touched_z is not None and pz <= self.touched_z:
                pz, vz, az = self.touched_z, 0.0, 0.0
        return (px, py, pz), (vx, vy, vz), (ax, ay, az)

    def touch(self, t: float, ankle_z: float) -> None:
        """The swing foot's contact sensor reports the ground at time t, the ankle at height ankle_z: past T* the
        late descent stops there (before T*, the planner decides whether the contact ends the step)."""
        if self.active and self.t_end is not None and t > self.t_end and self.touched_z is None:
            self.touched_z = float(ankle_z)

    def evaluate(self, t: float):
        """(p, v, a) of the ankle reference at time t, as arrays."""
        p, v, a = self._evaluate(float(t))
        return np.array(p), np.array(v), np.array(a)
