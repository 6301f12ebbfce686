"""Swing-foot (ankle) trajectories (paper V-E, eq. 14). No rclpy.

Horizontal: a quintic from the current reference state (position, velocity,
acceleration) to the planned foothold at the adapted step end T*, with zero
velocity and acceleration there; regenerated whenever the foothold or T*
changes, so the reference stays continuous up to acceleration.
Vertical: a quintic up to a fixed apex height at a fixed time, then a quintic
down to the landing height (the stance foot's height plus a small offset
below it), regenerated the same way; if contact is late the reference keeps
descending at a constant speed.
"""

from __future__ import annotations

import numpy as np


def quintic(p0, v0, a0, p1, v1, a1, T):
    """Coefficients c (6, ...) of p(t) = sum c_i t^i meeting the boundary conditions."""
    p0, v0, a0, p1, v1, a1 = (np.asarray(x, dtype=float) for x in (p0, v0, a0, p1, v1, a1))
    T = max(float(T), 1e-4)
    T2, T3, T4, T5 = T * T, T ** 3, T ** 4, T ** 5
    c0, c1, c2 = p0, v0, 0.5 * a0
    d = p1 - (c0 + c1 * T + c2 * T2)
    e = v1 - (c1 + 2 * c2 * T)
    f = a1 - 2 * c2
    c3 = (10 * d - 4 * e * T + 0.5 * f * T2) / T3
    c4 = (-15 * d + 7 * e * T - f * T2) / T4
    c5 = (6 * d - 3 * e * T + 0.5 * f * T2) / T5
    return np.array([c0, c1, c2, c3, c4, c5])


def eval_quintic(c, t):
    t = float(t)
    p = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))))
    v = c[1] + t * (2 * c[2] + t * (3 * c[3] + t * (4 * c[4] + t * 5 * c[5])))
    a = 2 * c[2] + t * (6 * c[3] + t * (12 * c[4] + t * 20 * c[5]))
    return p, v, a


class SwingTrajectory:
    def __init__(self, apex_height: float, apex_time: float, landing_offset: float, late_descent_speed: float):
        self.apex_height = apex_height
        self.apex_time = apex_time
        self.landing_offset = landing_offset
        self.late_descent_speed = late_descent_speed
        self.active = False

    def start(self, t_start: float, p: np.ndarray, v: np.ndarray | None = None) -> None:
        """A new swing from the lift-off state of the ankle."""
        self.t_start = t_start
        self.ground = float(p[2])
        self._xy = None
        self._z = None
        self._z_phase = None
        self.target = None
        self.t_end = None
        self.state = (np.asarray(p, dtype=float).copy(), np.zeros(3) if v is None else np.asarray(v, dtype=float),
                      np.zeros(3))
        self.active = True

    def update_plan(self, t: float, target_xy, t_end: float, landing_z: float) -> None:
        """Regenerate from the current reference state when the foothold or T* changed."""
        target = np.array([target_xy[0], target_xy[1], landing_z + self.landing_offset])
        if self.target is not None and abs(t_end - self.t_end) < 1e-6 and np.abs(target - self.target).max() <= 1e-6:
            return
        p, v, a = self.evaluate(t) if self._xy is not None else self.state
        remaining = max(t_end - t, 1e-3)
        self._xy = (t, quintic(p[0:2], v[0:2], a[0:2], target[0:2], np.zeros(2), np.zeros(2), remaining))
        tau = t - self.t_start
        if tau < self.apex_time:
            z_apex = self.ground + self.apex_height
            self._z = (t, quintic(p[2], v[2], a[2], z_apex, 0.0, 0.0, self.apex_time - tau), "up")
            self._z_down = None
        else:
            self._z = (t, quintic(p[2], v[2], a[2], target[2], 0.0, 0.0, remaining), "down")
        self.target, self.t_end = target, t_end

    def evaluate(self, t: float):
        """(p, v, a) of the ankle reference at time t."""
        t0, cxy = self._xy
        if t <= self.t_end:
            pxy, vxy, axy = eval_quintic(cxy, t - t0)
        else:
            pxy, vxy, axy = self.target[0:2], np.zeros(2), np.zeros(2)
        tz, cz, phase = self._z
        tau = t - self.t_start
        if phase == "up" and tau >= self.apex_time:  # the apex is passed: plan the descent from it
            pz, vz, az = eval_quintic(cz, (self.t_start + self.apex_time) - tz)
            self._z = (self.t_start + self.apex_time,
                       quintic(pz, vz, az, self.target[2], 0.0, 0.0, max(self.t_end - self.t_start - self.apex_time,
                                                                          1e-3)), "down")
            tz, cz, phase = self._z
        if t <= self.t_end or phase == "up":
            pz, vz, az = eval_quintic(cz, t - tz)
        else:  # late contact: keep descending
            pz = self.target[2] - self.late_descent_speed * (t - self.t_end)
            vz, az = -self.late_descent_speed, 0.0
        return (np.array([pxy[0], pxy[1], pz]), np.array([vxy[0], vxy[1], vz]), np.array([axy[0], axy[1], az]))
