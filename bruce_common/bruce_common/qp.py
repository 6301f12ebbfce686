"""Small QP backends behind one interface (no rclpy).

Problem form: minimise 0.5 x'Hx + f'x subject to lo <= A x <= hi, with
equality rows given as lo == hi. The sparsity pattern of H and A is fixed at
construction (``pattern``); each tick only values change, so OSQP is set up
once and updated with warm start, and DAQP keeps a persistent workspace.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

SOLVED = 1


@dataclass
class QPResult:
    x: np.ndarray
    status: int  # 1 = solved; anything else is a failure
    solve_time_us: float
    iterations: int = 0
    y: np.ndarray | None = None  # constraint multipliers where the backend gives them


class QPBackend:
    name = "base"

    def __init__(self, n: int, a_pattern: np.ndarray, h_pattern: np.ndarray, settings: dict | None = None):
        self.n = n
        self.m = a_pattern.shape[0]
        self.a_pattern = a_pattern.astype(bool)
        self.h_pattern = h_pattern.astype(bool)
        self.settings = settings or {}

    def solve(self, H, f, A, lo, hi, h_changed: bool = True) -> QPResult:  # pragma: no cover - interface
        """``h_changed=False`` promises H equals the previous call's (skips its update)."""
        raise NotImplementedError


class DaqpBackend(QPBackend):
    """Dense active-set solver with a persistent workspace (fastest here for this size)."""

    name = "daqp"

    def __init__(self, n, a_pattern, h_pattern, settings=None):
        super().__init__(n, a_pattern, h_pattern, settings)
        import daqp

        self._daqp = daqp
        self.model = None
        self.sense = np.zeros(self.m, dtype=np.int32)

    def solve(self, H, f, A, lo, hi, h_changed: bool = True) -> QPResult:
        eq = lo == hi
        eq_bytes = eq.tobytes()  # compared as bytes: np.array_equal costs 4 us more
        sense_changed = self.model is None or eq_bytes != self._eq_bytes
        t0 = time.perf_counter()
        if self.model is None:
            self._eq_bytes = eq_bytes
            self.sense[:] = np.where(eq, 5, 0)
            self.model = self._daqp.Model()
            self.model.setup(np.ascontiguousarray(H, dtype=float), f, np.ascontiguousarray(A, dtype=float), hi, lo,
                             self.sense)
        else:
            kw = {}
            if sense_changed:
                self._eq_bytes = eq_bytes
                self.sense[:] = np.where(eq, 5, 0)
                kw["sense"] = self.sense
            if h_changed:
                kw["H"] = H
            self.model.update(f=f, A=A, bupper=hi, blower=lo, **kw)
        x, _fval, flag, info = self.model.solve()
        dt = (time.perf_counter() - t0) * 1e6
        lam, iterations = None, 0
        if isinstance(info, dict):
            lam = info.get("lam")
            lam = np.asarray(lam) if lam is not None else np.zeros(self.m)
            iterations = int(info.get("iterations", 0))
        return QPResult(np.array(x), SOLVED if flag in (1, 2) else int(flag) or -1, dt, iterations, lam)


class OsqpBackend(QPBackend):
    """OSQP (the paper's solver): set up once on the fixed pattern, then update values
    and warm start every tick."""

    name = "osqp"

    def __init__(self, n, a_pattern, h_pattern, settings=None):
        super().__init__(n, a_pattern, h_pattern, settings)
        import osqp
        from scipy import sparse

        self._osqp, self._sparse = osqp, sparse
        # upper triangle of H, and A, as CSC with every pattern entry stored (explicit zeros kept)
        hp = np.triu(self.h_pattern | self.h_pattern.T)
        self._h_rows, self._h_cols = self._csc_indices(hp)
        self._a_rows, self._a_cols = self._csc_indices(self.a_pattern)
        self.solver = None

    @staticmethod
    def _csc_indices(pattern: np.ndarray):
        cols, rows = np.nonzero(pattern.T)  # column-major order = CSC data order
        return rows, cols

    def _csc(self, values, rows, cols, shape):
        m = self._sparse.csc_matrix((values, (rows, cols)), shape=shape)
        if m.nnz != len(values):  # the constructor must not have dropped explicit zeros
            m = self._sparse.csc_matrix((np.where(values == 0, 1.0, values), (rows, cols)), shape=shape)
            m.data[:] = values
        return m

    def solve(self, H, f, A, lo, hi, h_changed: bool = True) -> QPResult:
        h_vals = H[self._h_rows, self._h_cols] if h_changed or self.solver is None else None
        a_vals = A[self._a_rows, self._a_cols]
        t0 = time.perf_counter()
        if self.solver is None:
            self.solver = self._osqp.OSQP()
            opts = dict(verbose=False, polishing=False, warm_starting=True, eps_abs=1e-6, eps_rel=1e-6,
                        max_iter=4000)
            opts.update(self.settings)
            self.solver.setup(self._csc(h_vals, self._h_rows, self._h_cols, (self.n, self.n)), f,
                              self._csc(a_vals, self._a_rows, self._a_cols, (self.m, self.n)), lo, hi, **opts)
        else:
            if h_vals is None:
                self.solver.update(q=f, l=lo, u=hi, Ax=a_vals)
            else:
                self.solver.update(q=f, l=lo, u=hi, Px=h_vals, Ax=a_vals)
        res = self.solver.solve(raise_error=False)
        dt = (time.perf_counter() - t0) * 1e6
        ok = res.info.status_val == 1  # OSQP_SOLVED
        return QPResult(np.array(res.x), SOLVED if ok else int(res.info.status_val) or -1, dt,
                        int(res.info.iter), np.array(res.y))


BACKENDS = {"daqp": DaqpBackend, "osqp": OsqpBackend}


def make_backend(name: str, n: int, a_pattern: np.ndarray, h_pattern: np.ndarray, settings=None) -> QPBackend:
    try:
        cls = BACKENDS[name]
    except KeyError as exc:
        raise ValueError(f"unknown QP backend {name!r} (known: {sorted(BACKENDS)})") from exc
    return cls(n, a_pattern, h_pattern, settings)
