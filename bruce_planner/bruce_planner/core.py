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

from bruce_common.params import ParamValues
from bruce_common.qp import SOLVED, make_backend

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

    def __init__(self, p: ParamValues):
        self.p = p
        self.N = int(p.n_steps)
        self.n = 4 * self.N + 1
        self.m = 2 * self.N + 2 * self.N + 1  # dynamics (5b, 5c), reachability (5d), eta bounds (5e)
        self.ieta = 4 * self.N
        self.wb = np.asarray(p.w_b, dtype=float)
        self.wl = np.asarray(p.w_l, dtype=float)
        self.H = np.zeros((self.n, self.n))
        self._build_hessian()
        self.A = np.zeros((self.m, self.n))
        self.lo = np.zeros(self.m)
        self.hi = np.zeros(self.m)
        self.f = np.zeros(self.n)
        pattern = self._a_pattern()
        self.backend = make_backend(p.solver, self.n, pattern, self.H != 0, self._solver_settings())

    def _solver_settings(self) -> dict:
        if self.p.solver == "osqp":
            return {"eps_abs": self.p.osqp_eps, "eps_rel": self.p.osqp_eps}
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
        H[self.ieta, self.ieta] = 2 * self.p.w_eta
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

    def _prepare_updates(self) -> None:
        """Constant entries of A, and flat indices of the entries that change each tick,
        so an update is a handful of vectorised writes (no per-entry Python loop)."""
        N, n, A = self.N, self.n, self.A
        ks = np.arange(1, N + 1)
        ip = 4 * (ks - 1)
        for k in range(1, N + 1):
            r = 2 * (k - 1)
            for d in range(2):
                A[r + d, self.ip(k) + d] = A[r + d, self.ib(k) + d] = 1.0
                if k >= 2:
                    A[r + d, self.ip(k - 1) + d] = -1.0
        A[4 * N, self.ieta] = 1.0
        self._i_eta_col = np.array([0 * n + self.ieta, 1 * n + self.ieta])
        self._i_enom = np.array([(2 * (k - 1) + d) * n + self.ib(k - 1) + d for k in range(2, N + 1)
                                 for d in range(2)], dtype=int)
        # R_k^T block of reachability row pair k at columns p_k, and -R_k^T at p_(k-1)
        rr = 2 * N + 2 * (ks - 1)
        self._i_rt = np.array([[(rr[j] + a) * n + ip[j] + b for a in range(2) for b in range(2)]
                               for j in range(N)])
        self._i_rt_prev = np.array([[(rr[j] + a) * n + ip[j - 1] + b for a in range(2) for b in range(2)]
                                    for j in range(1, N)], dtype=int).reshape(-1, 4)
        # all of them in one write (each numpy call costs microseconds): eta's column, e^(omega T_nom), -R^T, R^T
        self._i_a = np.concatenate([self._i_eta_col, self._i_enom, self._i_rt_prev.ravel(), self._i_rt.ravel()])
        self._reach = slice(2 * N, 4 * N)
        self._box = {left: self.step_box(left) for left in (True, False)}

    def update_and_solve(self, q: StepQPInput) -> StepQPOutput:
        """Write this tick's values into the fixed pattern and solve. The few changing
        numbers are computed with Python floats and written with a handful of
        vectorised numpy calls: on this machine each small numpy call costs several
        microseconds, more than the arithmetic."""
        p, N = self.p, self.N
        if not hasattr(self, "_i_rt"):
            self._prepare_updates()
        A, lo, hi = self.A, self.lo, self.hi
        w = q.omega
        t_nom, width = p.t_nom, p.step_width
        e_nom = math.exp(w * t_nom)
        vx, vy, wz = float(q.cmd[0]), float(q.cmd[1]), float(q.cmd[2])
        p0x, p0y = float(q.p0[0]), float(q.p0[1])
        bl = nominal_pattern(vx, vy, w, t_nom, width, True, wz)[1]
        br = nominal_pattern(vx, vy, w, t_nom, width, False, wz)[1]
        wbx, wby = float(self.wb[0]), float(self.wb[1])
        wlx, wly = float(self.wl[0]), float(self.wl[1])
        f = [0.0] * self.n
        rt, lo_r, hi_r = [], [], []
        left_first = q.stance == RIGHT
        for k in range(N):
            left = left_first if k % 2 == 0 else not left_first
            sgn = 1.0 if left else -1.0
            lx, ly = vx * t_nom, vy * t_nom + sgn * width
            bx, by = (float(bl[0]), float(bl[1])) if left else (float(br[0]), float(br[1]))
            h = q.heading + (k + 1) * wz * t_nom
            c, s_ = math.cos(h), math.sin(h)
            rlx, rly = c * lx - s_ * ly, s_ * lx + c * ly
            ip, ib = 4 * k, 4 * k + 2
            f[ib] = -2 * wbx * (c * bx - s_ * by)
            f[ib + 1] = -2 * wby * (s_ * bx + c * by)
            f[ip] += -2 * wlx * rlx
            f[ip + 1] += -2 * wly * rly
            if k >= 1:
                f[ip - 4] += 2 * wlx * rlx
                f[ip - 3] += 2 * wly * rly
            rt.append((c, s_, -s_, c))
            (mnx, mny), (mxx, mxy) = self._box[left]
            ox, oy = (c * p0x + s_ * p0y, -s_ * p0x + c * p0y) if k == 0 else (0.0, 0.0)
            lo_r += (mnx + ox, mny + oy)
            hi_r += (mxx + ox, mxy + oy)
        f[0] += -2 * wlx * p0x
        f[1] += -2 * wly * p0y
        f[self.ieta] = -2 * p.w_eta * e_nom
        self.f[:] = f
        decay = math.exp(-w * q.t0)
        A.flat[self._i_a] = [-(float(q.xi[0]) - p0x) * decay, -(float(q.xi[1]) - p0y) * decay,
                             *([-e_nom] * len(self._i_enom)), *(-v for r in rt[1:] for v in r),
                             *(v for r in rt for v in r)]
        lo[0], lo[1] = p0x, p0y
        hi[0], hi[1] = p0x, p0y
        lo[self._reach] = lo_r
        hi[self._reach] = hi_r
        lo[4 * N], hi[4 * N] = math.exp(w * p.t_min), math.exp(w * p.t_max)
        if p.debug_checks:
            self.internal_checks(q)
        res = self.backend.solve(self.H, self.f, A, lo, hi, h_changed=False)  # H is constant
        x = res.x
        ok = res.status == SOLVED and x is not None and bool(np.isfinite(x).all())
        if not ok:
            return StepQPOutput(None, None, math.nan, math.nan, res.status if res.status != SOLVED else -10,
                                res.solve_time_us, x)
        eta = float(x[self.ieta])
        duration = math.log(eta) / w if eta > 0 else math.nan
        xs = x[:4 * N].reshape(N, 4)
        return StepQPOutput(xs[:, 0:2], xs[:, 2:4], duration, eta, SOLVED, res.solve_time_us, x)

    # --- the layout by name: what the flat-index writes above must equal --------------------------------------
    def column_names(self) -> list[str]:
        """x = [p_1, b_1, ..., p_N, b_N, eta]."""
        return [f"{v}{k}{a}" for k in range(1, self.N + 1) for v in ("p", "b") for a in "xy"] + ["eta"]

    def row_blocks(self) -> dict[str, slice]:
        """The constraint rows by name: (5b) for step 1, (5c) for steps 2..N, (5d) per step, (5e)."""
        N = self.N
        rows = {"5b dynamics k=1": slice(0, 2)}
        rows.update({f"5c dynamics k={k}": slice(2 * (k - 1), 2 * k) for k in range(2, N + 1)})
        rows.update({f"5d reach k={k}": slice(2 * N + 2 * (k - 1), 2 * N + 2 * k) for k in range(1, N + 1)})
        rows["5e timing"] = slice(4 * N, 4 * N + 1)
        return rows

    def build_dense(self, q: StepQPInput) -> tuple:
        """(A, lo, hi, f) of eq. (5) for ``q`` written block by block from the equations in the module docstring:
        slow and readable. ``update_and_solve`` writes the same numbers through flat indices (fast);
        ``internal_checks`` compares the two."""
        p, N = self.p, self.N
        A, lo, hi, f = np.zeros((self.m, self.n)), np.zeros(self.m), np.zeros(self.m), np.zeros(self.n)
        rows, I2 = self.row_blocks(), np.eye(2)
        w, t_nom = q.omega, p.t_nom
        e_nom = math.exp(w * t_nom)
        P = {k: slice(self.ip(k), self.ip(k) + 2) for k in range(1, N + 1)}
        B = {k: slice(self.ib(k), self.ib(k) + 2) for k in range(1, N + 1)}
        p0, xi = np.asarray(q.p0, dtype=float), np.asarray(q.xi, dtype=float)
        vx, vy, wz = (float(c) for c in q.cmd)
        left = q.stance == RIGHT  # the first step is taken with the foot that is not the stance foot
        wl, wb = self.wl, self.wb
        for k in range(1, N + 1):
            R = rot2(q.heading + k * wz * t_nom)
            l_nom, b_nom = nominal_pattern(vx, vy, w, t_nom, p.step_width, left, wz)
            if k == 1:  # (5b): p_1 + b_1 - (xi - p_0) e^(-omega t_0) eta = p_0
                r = rows["5b dynamics k=1"]
                A[r, P[1]], A[r, B[1]] = I2, I2
                A[r, self.ieta] = -(xi - p0) * math.exp(-w * q.t0)
                lo[r] = hi[r] = p0
            else:  # (5c): p_k + b_k - p_(k-1) - e^(omega T_nom) b_(k-1) = 0
                r = rows[f"5c dynamics k={k}"]
                A[r, P[k]], A[r, B[k]], A[r, P[k - 1]], A[r, B[k - 1]] = I2, I2, -I2, -e_nom * I2
            r = rows[f"5d reach k={k}"]  # (5d): l_min <= R_k^T (p_k - p_(k-1)) <= l_max, p_0 a constant
            box_lo, box_hi = self.step_box(left)
            A[r, P[k]] = R.T
            if k == 1:
                lo[r], hi[r] = box_lo + R.T @ p0, box_hi + R.T @ p0
            else:
                A[r, P[k - 1]] = -R.T
                lo[r], hi[r] = box_lo, box_hi
            # cost: ||b_k - R b_nom||^2_Wb + ||p_k - p_(k-1) - R l_nom||^2_Wl (Wl, Wb diagonal in the world frame)
            f[B[k]] += -2 * wb * (R @ b_nom)
            f[P[k]] += -2 * wl * (R @ l_nom + (p0 if k == 1 else 0.0))
            if k >= 2:
                f[P[k - 1]] += 2 * wl * (R @ l_nom)
            left = not left
        r = rows["5e timing"]  # (5e): e^(omega T_min) <= eta <= e^(omega T_max)
        A[r, self.ieta] = 1.0
        lo[r], hi[r] = math.exp(w * p.t_min), math.exp(w * p.t_max)
        f[self.ieta] = -2 * p.w_eta * e_nom
        return A, lo, hi, f

    def internal_checks(self, q: StepQPInput, tol: float = 1e-9) -> None:
        """The problem the fast path wrote for ``q`` equals ``build_dense(q)`` (run before every solve with the
        ``debug_checks`` parameter; always in the tests). Raises AssertionError naming the block and column."""
        A, lo, hi, f = self.build_dense(q)
        cols = self.column_names()
        for name, r in self.row_blocks().items():
            bad = np.argwhere(np.abs(self.A[r] - A[r]) > tol)
            if len(bad):
                i, j = bad[0]
                raise AssertionError(f"A[{name} row {i}, {cols[j]}] = {self.A[r][i, j]!r}, expected {A[r][i, j]!r}")
            for vec, ref, label in ((self.lo, lo, "lo"), (self.hi, hi, "hi")):
                if np.any(np.abs(vec[r] - ref[r]) > tol):
                    raise AssertionError(f"{label}[{name}] = {vec[r]}, expected {ref[r]}")
        bad = np.flatnonzero(np.abs(self.f - f) > tol)
        if len(bad):
            raise AssertionError(f"f[{cols[bad[0]]}] = {self.f[bad[0]]!r}, expected {f[bad[0]]!r}")

    def annotated(self, A: np.ndarray | None = None) -> str:
        """The constraint matrix as a table with the row blocks and columns by name (zeros as '.'), for review."""
        A = self.A if A is None else A
        cols = self.column_names()
        width = 9
        lines = [" " * 22 + "".join(f"{c:>{width}}" for c in cols)]
        for name, r in self.row_blocks().items():
            for i in range(r.start, r.stop):
                cells = "".join(f"{'.':>{width}}" if v == 0 else f"{v:>{width}.3g}" for v in A[i])
                label = f"{name} {'xy'[i - r.start]}" if r.stop - r.start > 1 else name
                lines.append(f"{label:<22}{cells}")
        return "\n".join(lines)

    def step_box(self, step_is_left: bool):
        """(l_min, l_max) in the step frame; lateral bounds keep the legs from crossing."""
        p = self.p
        if step_is_left:
            return (np.array([-p.step_length_max, p.step_width_min]),
                    np.array([p.step_length_max, p.step_width_max]))
        return (np.array([-p.step_length_max, -p.step_width_max]),
                np.array([p.step_length_max, -p.step_width_min]))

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
    reason: str = ""  # a fault (no touchdown in time): the plan must not be followed
    command: np.ndarray = field(default_factory=lambda: np.zeros(3))  # the filtered command the gait follows

    @property
    def usable(self) -> bool:
        return self.valid and not self.reason


class CommandFilter:
    """/cmd_vel -> the command the gait uses: clamped per axis, NaN/inf rejected,
    decays to zero when stale, and moved towards the target by a bounded amount per step."""

    def __init__(self, p: ParamValues):
        self.p = p
        self.limits = np.array([p.max_vx, p.max_vy, p.max_wz])
        self.mins = np.array([-p.max_vx_backward, -p.max_vy, -p.max_wz])
        self.step_delta = np.array([p.cmd_step_delta_vx, p.cmd_step_delta_vy, p.cmd_step_delta_wz])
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
        return self.last_time is None or now - self.last_time > self.p.cmd_timeout_s

    def on_step(self, now: float) -> np.ndarray:
        """Called at each touchdown: move the active command towards the target."""
        target = np.zeros(3) if self.stale(now) else self.target
        self.active = self.active + np.clip(target - self.active, -self.step_delta, self.step_delta)
        return self.active


class FootstepPlanner:
    """Owns the gait phase (alternating single stance, no double stance) and replans
    the next N steps with the DCM QP every tick."""

    def __init__(self, p: ParamValues):
        self.p = p
        self.qp = DcmStepQP(p)
        self.cmd = CommandFilter(p)
        self.vel_scale = np.asarray(p.vel_scale, dtype=float)
        self.vel_offset = np.asarray(p.vel_offset, dtype=float)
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
        self.duration = p.t_nom
        self.step_count = 0
        self.fault = ""
        n = self.qp.N
        self.plan = Plan(True, stance, t, 0.0, p.t_nom, p.t_nom, self.stance_foot.copy(),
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
        if swing_contact and elapsed >= max(p.t_min_contact, self.duration - p.early_contact_window):
            self._switch(t, feet, heading)
            elapsed = 0.0
            touchdown = True
        elif elapsed > self.duration + p.max_overrun:
            self.fault = f"no touchdown {elapsed - self.duration:.3f} s after the planned step end"
        remaining = self.duration - elapsed
        if remaining > p.adapt_cutoff or touchdown:
            out = self.qp.update_and_solve(StepQPInput(np.asarray(xi[:2], dtype=float), self.stance_foot[:2],
                                                       elapsed, omega, self.stance, self.heading,
                                                       self.planned_velocity()))
            self.last_qp_us = out.solve_time_us
            if out.status == SOLVED and math.isfinite(out.duration):
                footholds = np.empty((self.qp.N, 3))  # a new array per plan (a plan is held by its users)
                footholds[:, 0:2] = out.footholds
                footholds[:, 2] = self.stance_foot[2]
                plan = Plan(True, self.stance, self.phase_start, elapsed, out.duration, p.t_nom,
                            self.stance_foot.copy(), footholds, out.offsets, omega, self.step_count)
                self.duration = out.duration
            else:
                self.qp_failures += 1  # keep the previous plan for this tick
                plan = self.plan
        plan.elapsed = elapsed
        plan.phase_start = self.phase_start
        plan.touchdown = touchdown
        plan.reason = self.fault
        plan.command = self.cmd.active
        self.plan = plan
        return plan

    def planned_velocity(self) -> np.ndarray:
        """The velocity the step pattern is planned for: the filtered command through the
        velocity calibration (the whole-body robot does not walk exactly the LIPM's speed)."""
        return self.cmd.active * self.vel_scale + self.vel_offset

    def _switch(self, t: float, feet: dict, heading: float) -> None:
        self.stance = LEFT if self.stance == RIGHT else RIGHT
        self.stance_foot = np.asarray(feet[self.stance], dtype=float).copy()
        self.phase_start = t
        self.heading = heading
        self.duration = self.p.t_nom
        self.step_count += 1
        self.fault = ""
        self.cmd.on_step(t)
