"""DCM footstep planner with step location and timing adaptation (paper IV, eq. 2-6).

Plain classes, numpy in and out, no rclpy.

The QP (eq. 5), for N_s steps, in the decision vector
    x = [p_1, b_1, p_2, b_2, ..., p_N, b_N, eta]        (4 N + 1 values)
with p_k the footholds, b_k = xi_k - p_k the DCM offsets at the end of step k
and eta = e^(omega T) for the current step:

    min  sum_k ||b_k - R_k b_k^nom||^2_Wb + ||l_k - R_k l_k^nom||^2_Wl + w_eta (eta - e^(omega T_nom))^2
    s.t. p_1 + b_1 - (xi_meas - p_0) e^(-omega t_0) eta = p_0                          (5b)
         p_k + b_k - p_(k-1) - e^(omega T_nom) b_(k-1) = 0,  k >= 2                    (5c)
         l_min(side_k) <= R_k^T (p_k - p_(k-1)) <= l_max(side_k)                       (5d)
         e^(omega T_min) <= eta <= e^(omega T_max)                                      (5e)

(5b) carries the factor eta that the extracted paper text drops: it is where
the timing enters, and it keeps the problem linear.

Nominal pattern (the step-timing-adaptation literature, derived in the
README): for a velocity command (v_x, v_y) in the heading frame and a step
width w, a periodic LIPM gait with step duration T and E = e^(omega T) has
    l^nom = (v_x T, v_y T + s w),   s = +1 stepping with the left foot, -1 with the right
    b^nom = (v_x T / (E - 1),  v_y T / (E - 1) - s w / (1 + E))
from b_k = E b_(k-1) - l_k with b_k periodic (sagittal) or alternating (lateral).
The step frames turn with the yaw-rate command: R_k = R(psi_0 + k wz T_nom),
and the offsets then solve the rotated periodic relation (nominal_pattern).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .qp import SOLVED, make_backend

GRAVITY = 9.81
LEFT, RIGHT = 0, 1  # stance side codes (FootstepPlan.STANCE_LEFT / STANCE_RIGHT)


def rot2(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def nominal_pattern(vx: float, vy: float, omega: float, t_nom: float, width: float, step_is_left: bool,
                    wz: float = 0.0):
    """(l^nom, b^nom) in the step frame, see the module docstring.

    With a yaw rate the step frames turn by d = wz T_nom per step, and the periodic
    offsets solve b_k = M b_(k-1) - l_k with M = E R(-d) (the previous offset seen
    from the new frame): for the two alternating steps, (I - M^2) b_a = -(M l_b + l_a).
    Without turning this is b = (v T / (E - 1), v_y T / (E - 1) - s w / (1 + E))."""
    e = math.exp(omega * t_nom)
    s = 1.0 if step_is_left else -1.0
    l_this = np.array([vx * t_nom, vy * t_nom + s * width])
    if wz == 0.0:
        b_nom = np.array([vx * t_nom / (e - 1.0), vy * t_nom / (e - 1.0) - s * width / (1.0 + e)])
        return l_this, b_nom
    l_prev = np.array([vx * t_nom, vy * t_nom - s * width])
    m = e * rot2(-wz * t_nom)
    b_nom = -np.linalg.solve(np.eye(2) - m @ m, m @ l_prev + l_this)
    return l_this, b_nom


@dataclass
class StepQPInput:
    xi: np.ndarray  # measured DCM (2)
    p0: np.ndarray  # stance foot (2)
    t0: float  # time elapsed in the current step [s]
    omega: float
    stance: int  # LEFT or RIGHT
    heading: float  # yaw of the current step frame [rad]
    cmd: np.ndarray  # (vx, vy, wz) in the heading frame


@dataclass
class StepQPOutput:
    footholds: np.ndarray  # (N, 2)
    offsets: np.ndarray  # (N, 2)
    duration: float  # T* [s]
    eta: float
    status: int
    solve_time_us: float
    x: np.ndarray = field(repr=False, default=None)


class DcmStepQP:
    """Builds eq. (5) with a fixed sparsity pattern and solves it with a backend."""

    def __init__(self, p: dict):
        self.p = p
        self.N = int(p["n_steps"])
        self.n = 4 * self.N + 1
        self.m = 2 * self.N + 2 * self.N + 1  # dynamics (5b, 5c), reachability (5d), eta bounds (5e)
        self.ieta = 4 * self.N
        self.wb = np.asarray(p["w_b"], dtype=float)
        self.wl = np.asarray(p["w_l"], dtype=float)
        self.H = np.zeros((self.n, self.n))
        self._build_hessian()
        self.A = np.zeros((self.m, self.n))
        self.lo = np.zeros(self.m)
        self.hi = np.zeros(self.m)
        self.f = np.zeros(self.n)
        pattern = self._a_pattern()
        self.backend = make_backend(p["solver"], self.n, pattern, self.H != 0, self._solver_settings())
        self.reference = None  # a second backend for cross-checks (tests)

    def _solver_settings(self) -> dict:
        if self.p["solver"] == "osqp":
            return {"eps_abs": self.p["osqp_eps"], "eps_rel": self.p["osqp_eps"]}
        return {}

    def ip(self, k):  # index of p_k (k = 1..N)
        return 4 * (k - 1)

    def ib(self, k):
        return 4 * (k - 1) + 2

    def _build_hessian(self) -> None:
        """0.5 x'Hx: ||b - R b_nom||_Wb and ||p_k - p_(k-1) - R l_nom||_Wl, and w_eta (eta - E)^2."""
        H = self.H
        for k in range(1, self.N + 1):
            ip, ib = self.ip(k), self.ib(k)
            for d in range(2):
                H[ib + d, ib + d] += 2 * self.wb[d]
                H[ip + d, ip + d] += 2 * self.wl[d]
                if k >= 2:
                    iq = self.ip(k - 1)
                    H[iq + d, iq + d] += 2 * self.wl[d]
                    H[ip + d, iq + d] -= 2 * self.wl[d]
                    H[iq + d, ip + d] -= 2 * self.wl[d]
        H[self.ieta, self.ieta] = 2 * self.p["w_eta"]
        # Wl is diagonal in the world frame only if it is isotropic; the rotated weight
        # R Wl R^T is used when it is not (see _cost_rotation).
        self._isotropic = bool(self.wl[0] == self.wl[1] and self.wb[0] == self.wb[1])

    def _a_pattern(self) -> np.ndarray:
        pat = np.zeros((self.m, self.n), dtype=bool)
        N = self.N
        for k in range(1, N + 1):
            r = 2 * (k - 1)
            for d in range(2):
                pat[r + d, self.ip(k) + d] = pat[r + d, self.ib(k) + d] = True
                if k == 1:
                    pat[r + d, self.ieta] = True
                else:
                    pat[r + d, self.ip(k - 1) + d] = pat[r + d, self.ib(k - 1) + d] = True
            rr = 2 * N + 2 * (k - 1)  # reachability rows: R_k^T (p_k - p_(k-1)), full 2x2 blocks
            pat[rr:rr + 2, self.ip(k):self.ip(k) + 2] = True
            if k >= 2:
                pat[rr:rr + 2, self.ip(k - 1):self.ip(k - 1) + 2] = True
        pat[4 * N, self.ieta] = True
        return pat

    def update_and_solve(self, q: StepQPInput) -> StepQPOutput:
        p, N = self.p, self.N
        A, lo, hi, f = self.A, self.lo, self.hi, self.f
        w = q.omega
        e_nom = math.exp(w * p["t_nom"])
        vx, vy, wz = q.cmd
        f[:] = 0.0
        if not self._isotropic:
            raise ValueError("planner weights w_b and w_l must be isotropic (equal x and y)")
        for k in range(1, N + 1):
            step_is_left = (q.stance == RIGHT) if k % 2 == 1 else (q.stance == LEFT)
            heading = q.heading + k * wz * p["t_nom"]
            R = rot2(heading)
            l_nom, b_nom = nominal_pattern(vx, vy, w, p["t_nom"], p["step_width"], step_is_left, wz)
            ip, ib = self.ip(k), self.ib(k)
            rb, rl = R @ b_nom, R @ l_nom
            f[ib:ib + 2] += -2 * self.wb * rb
            f[ip:ip + 2] += -2 * self.wl * rl
            if k >= 2:
                f[self.ip(k - 1):self.ip(k - 1) + 2] += 2 * self.wl * rl
            else:
                f[ip:ip + 2] += -2 * self.wl * q.p0  # l_1 = p_1 - p_0, p_0 known
            # dynamics rows
            r = 2 * (k - 1)
            for d in range(2):
                A[r + d, ip + d] = 1.0
                A[r + d, ib + d] = 1.0
                if k == 1:
                    A[r + d, self.ieta] = -(q.xi[d] - q.p0[d]) * math.exp(-w * q.t0)
                    lo[r + d] = hi[r + d] = q.p0[d]
                else:
                    A[r + d, self.ip(k - 1) + d] = -1.0
                    A[r + d, self.ib(k - 1) + d] = -e_nom
                    lo[r + d] = hi[r + d] = 0.0
            # reachability rows in the step frame
            rr = 2 * N + 2 * (k - 1)
            A[rr:rr + 2, ip:ip + 2] = R.T
            if k >= 2:
                A[rr:rr + 2, self.ip(k - 1):self.ip(k - 1) + 2] = -R.T
                offset = np.zeros(2)
            else:
                offset = R.T @ q.p0
            lmin, lmax = self.step_box(step_is_left)
            lo[rr:rr + 2] = lmin + offset
            hi[rr:rr + 2] = lmax + offset
        A[4 * N, self.ieta] = 1.0
        eta_lo, eta_hi = math.exp(w * p["t_min"]), math.exp(w * p["t_max"])
        f[self.ieta] = -2 * p["w_eta"] * e_nom
        lo[4 * N], hi[4 * N] = eta_lo, eta_hi
        res = self.backend.solve(self.H, f, A, lo, hi)
        x = res.x
        ok = res.status == SOLVED and x is not None and np.all(np.isfinite(x))
        eta = float(x[self.ieta]) if ok else math.nan
        duration = math.log(eta) / w if ok and eta > 0 else math.nan
        foot = np.array([x[self.ip(k):self.ip(k) + 2] for k in range(1, N + 1)]) if ok else None
        offs = np.array([x[self.ib(k):self.ib(k) + 2] for k in range(1, N + 1)]) if ok else None
        return StepQPOutput(foot, offs, duration, eta, res.status if ok else (res.status if res.status != SOLVED
                                                                                 else -10),
                            res.solve_time_us, x)

    def step_box(self, step_is_left: bool):
        """(l_min, l_max) in the step frame; lateral bounds keep the legs from crossing."""
        p = self.p
        if step_is_left:
            return (np.array([-p["step_length_max"], p["step_width_min"]]),
                    np.array([p["step_length_max"], p["step_width_max"]]))
        return (np.array([-p["step_length_max"], -p["step_width_max"]]),
                np.array([p["step_length_max"], -p["step_width_min"]]))

    def cost(self, x: np.ndarray) -> float:
        """The objective of the last update (without its constant term)."""
        return float(0.5 * x @ self.H @ x + self.f @ x)


@dataclass
class Plan:
    """What the planner publishes (bruce_msgs/FootstepPlan)."""

    valid: bool
    stance: int
    phase_start: float
    elapsed: float
    duration: float  # T*
    nominal_duration: float
    stance_foot: np.ndarray  # (3,)
    footholds: np.ndarray  # (N, 3)
    offsets: np.ndarray  # (N, 2)
    omega: float
    step_count: int
    touchdown: bool = False  # this tick switched the stance
    reason: str = ""


class CommandFilter:
    """/cmd_vel -> the command the gait uses: clamped per axis, NaN/inf rejected,
    decays to zero when stale, and moved towards the target by a bounded amount per step."""

    def __init__(self, p: dict):
        self.p = p
        self.limits = np.array([p["max_vx"], p["max_vy"], p["max_wz"]])
        self.mins = np.array([-p["max_vx_backward"], -p["max_vy"], -p["max_wz"]])
        self.step_delta = np.array([p["cmd_step_delta_vx"], p["cmd_step_delta_vy"], p["cmd_step_delta_wz"]])
        self.target = np.zeros(3)
        self.active = np.zeros(3)
        self.last_time: float | None = None
        self.rejected = 0
        self.clamped = 0

    def set(self, cmd, now: float) -> bool:
        cmd = np.asarray(cmd, dtype=float)
        if cmd.shape != (3,) or not np.all(np.isfinite(cmd)):
            self.rejected += 1
            return False
        clipped = np.clip(cmd, self.mins, self.limits)
        if np.any(clipped != cmd):
            self.clamped += 1
        self.target = clipped
        self.last_time = now
        return True

    def stale(self, now: float) -> bool:
        return self.last_time is None or now - self.last_time > self.p["cmd_timeout_s"]

    def on_step(self, now: float) -> np.ndarray:
        """Called at each touchdown: move the active command towards the target."""
        target = np.zeros(3) if self.stale(now) else self.target
        self.active = self.active + np.clip(target - self.active, -self.step_delta, self.step_delta)
        return self.active


class FootstepPlanner:
    """Owns the gait phase (alternating single stance, no double stance) and replans
    the next N steps with the DCM QP every tick."""

    def __init__(self, p: dict):
        self.p = p
        self.qp = DcmStepQP(p)
        self.cmd = CommandFilter(p)
        self.walking = False
        self.qp_failures = 0
        self.last_qp_us = 0.0
        self.plan: Plan | None = None
        self.fault = ""

    def start(self, t: float, stance: int, stance_foot: np.ndarray, omega: float, heading: float) -> None:
        p = self.p
        self.walking = True
        self.stance = stance
        self.phase_start = t
        self.stance_foot = np.asarray(stance_foot, dtype=float).copy()
        self.heading = heading
        self.duration = p["t_nom"]
        self.step_count = 0
        self.fault = ""
        n = self.qp.N
        self.plan = Plan(True, stance, t, 0.0, p["t_nom"], p["t_nom"], self.stance_foot.copy(),
                         np.tile(self.stance_foot, (n, 1)), np.zeros((n, 2)), omega, 0)

    def stop(self) -> None:
        self.walking = False

    def tick(self, t: float, xi: np.ndarray, omega: float, heading: float, feet: dict,
             swing_contact: bool) -> Plan:
        """One replan. ``feet``: measured sole positions {LEFT: (3,), RIGHT: (3,)};
        ``swing_contact``: a toe or heel switch of the swing foot is closed."""
        p = self.p
        plan = self.plan
        elapsed = t - self.phase_start
        touchdown = False
        # Step end: time is up and the swing foot touches (after a minimum time), or a late
        # contact during the continued descent; a bounded overrun is a fault.
        if swing_contact and elapsed >= max(p["t_min_contact"], self.duration - p["early_contact_window"]):
            self._switch(t, feet, heading)
            elapsed = 0.0
            touchdown = True
        elif elapsed > self.duration + p["max_overrun"]:
            self.fault = f"no touchdown {elapsed - self.duration:.3f} s after the planned step end"
        remaining = self.duration - elapsed
        if remaining > p["adapt_cutoff"] or touchdown:
            out = self.qp.update_and_solve(StepQPInput(np.asarray(xi[:2], dtype=float), self.stance_foot[:2],
                                                       elapsed, omega, self.stance, self.heading, self.cmd.active))
            self.last_qp_us = out.solve_time_us
            if out.status == SOLVED and math.isfinite(out.duration):
                z = self.stance_foot[2]
                plan = Plan(True, self.stance, self.phase_start, elapsed, out.duration, p["t_nom"],
                            self.stance_foot.copy(), np.c_[out.footholds, np.full(self.qp.N, z)], out.offsets,
                            omega, self.step_count)
                self.duration = out.duration
            else:
                self.qp_failures += 1  # keep the previous plan for this tick
                plan = self.plan
        plan.elapsed = elapsed
        plan.phase_start = self.phase_start
        plan.touchdown = touchdown
        plan.reason = self.fault
        self.plan = plan
        return plan

    def _switch(self, t: float, feet: dict, heading: float) -> None:
        self.stance = LEFT if self.stance == RIGHT else RIGHT
        self.stance_foot = np.asarray(feet[self.stance], dtype=float).copy()
        self.phase_start = t
        self.heading = heading
        self.duration = self.p["t_nom"]
        self.step_count += 1
        self.fault = ""
        self.cmd.on_step(t)
