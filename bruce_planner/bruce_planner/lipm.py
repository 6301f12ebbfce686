"""Point-foot LIPM with instantaneous steps, driven by the footstep planner (no rclpy).

Used for the nominal-pattern study of the paper's Fig. 3 and for the
closed-loop push-recovery study (largest recoverable impulse per direction).
"""

from __future__ import annotations

import math

import numpy as np

from bruce_common.params import ParamValues
from bruce_description.model import GRAVITY

from .core import LEFT, RIGHT, FootstepPlanner


class LipmWalker:
    def __init__(self, params: ParamValues, com_height: float, mass: float = 4.45, dt: float = 0.002):
        self.p = params
        self.z = com_height
        self.omega = math.sqrt(GRAVITY / com_height)
        self.mass = mass
        self.dt = dt
        # the ideal LIPM walks exactly the planned velocity: no whole-body velocity calibration
        self.planner = FootstepPlanner(params.replace(vel_scale=[1.0, 1.0, 1.0], vel_offset=[0.0, 0.0, 0.0]))
        self.t = 0.0
        self.feet = {LEFT: np.array([0.0, params.step_width / 2, 0.0]),
                     RIGHT: np.array([0.0, -params.step_width / 2, 0.0])}
        self.stance = RIGHT
        self.c = np.zeros(2)
        self.cd = np.zeros(2)
        self._push_dv = np.zeros(2)  # the velocity change a pushed tick adds
        self._push_ticks = 0  # the ticks the push still acts over

    def start_on_nominal(self, cmd) -> None:
        """Start on the periodic nominal orbit of the command (stance right, t = 0)."""
        from .core import nominal_pattern

        self.planner.cmd.active = np.asarray(cmd, dtype=float)
        self.planner.cmd.target = self.planner.cmd.active.copy()
        self.planner.cmd.last_time = math.inf  # commands never go stale in the study
        p0 = self.feet[RIGHT][:2]
        l_nom, b_nom = nominal_pattern(cmd[0], cmd[1], self.omega, self.p.t_nom, self.p.step_width, True)
        xi_end = p0 + l_nom + b_nom  # DCM at the end of this step
        xi0 = p0 + (xi_end - p0) * math.exp(-self.omega * self.p.t_nom)
        # The DCM starts on the nominal orbit; the CoM halfway between the foot and the DCM
        # (not on its own orbit: its stable dynamics converge within a few steps, see Fig. 3).
        self.c = p0 + 0.5 * (xi0 - p0)
        self.cd = self.omega * (xi0 - self.c)
        self.planner.start(0.0, RIGHT, self.feet[RIGHT], self.omega, 0.0)

    @property
    def dcm(self) -> np.ndarray:
        return self.c + self.cd / self.omega

    def push(self, impulse, duration: float = 0.0) -> None:
        """A push of ``impulse`` [N s] from the next tick on: instantaneous, or a constant force over ``duration``
        [s] (as the whole-body robot is pushed), one equal velocity change per tick."""
        self._push_ticks = max(1, round(duration / self.dt))
        self._push_dv = np.asarray(impulse, dtype=float) / self.mass / self._push_ticks

    def step(self, push_velocity: np.ndarray | None = None) -> None:
        w, dt = self.omega, self.dt
        if self._push_ticks:
            self.cd = self.cd + self._push_dv
            self._push_ticks -= 1
        if push_velocity is not None:
            self.cd = self.cd + push_velocity
        plan = self.planner.plan
        p = self.feet[self.stance][:2]
        ch, sh = math.cosh(w * dt), math.sinh(w * dt)
        c0, cd0 = self.c - p, self.cd
        self.c = p + c0 * ch + cd0 / w * sh
        self.cd = c0 * w * sh + cd0 * ch
        self.t += dt
        elapsed = self.t - self.planner.phase_start
        touch = elapsed >= self.planner.duration - 1e-9
        if touch:  # the swing foot lands exactly on the plan
            swing = LEFT if self.stance == RIGHT else RIGHT
            self.feet[swing] = plan.footholds[0].copy()
            self.stance = swing
        self.planner.tick(self.t, self.dcm, w, 0.0, self.feet, swing_contact=touch)

    def viable(self) -> bool:
        """The DCM stays within reach of the stance foot (a generous bound)."""
        return bool(np.linalg.norm(self.dcm - self.feet[self.stance][:2]) < 0.6)


def run_push(params: ParamValues, com_height: float, impulse: np.ndarray, t_push: float = 1.0, duration: float = 4.0,
             cmd=(0.0, 0.0, 0.0), mass: float = 4.45, push_duration: float = 0.0) -> bool:
    """True if the LIPM walker recovers from a push of ``impulse`` [N s] at ``t_push``: instantaneous, or a
    constant force over ``push_duration`` [s] (as the whole-body robot is pushed)."""
    walker = LipmWalker(params, com_height, mass)
    walker.start_on_nominal(cmd)
    pushed = False
    while walker.t < duration:
        if not pushed and walker.t >= t_push - 1e-12:
            walker.push(impulse, push_duration)
            pushed = True
        walker.step()
        if not walker.viable():
            return False
    # recovered: back near the nominal DCM offset at the end
    return bool(np.linalg.norm(walker.cd - np.asarray(cmd[:2])) < 0.3)


def max_recoverable_impulse(params: ParamValues, com_height: float, direction, lo: float = 0.0, hi: float = 20.0,
                            tol: float = 0.05, **kw) -> float:
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    if not run_push(params, com_height, lo * d, **kw):
        return 0.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if run_push(params, com_height, mid * d, **kw):
            lo = mid
        else:
            hi = mid
    return lo
