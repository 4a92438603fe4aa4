"""Quadratic programs and the solvers that solve them.

A :class:`QP` is ``min ½ zᵀ P z + cᵀ z  s.t.  A z = b,  G z ≥ h,  lb ≤ z ≤ ub`` with sparse
P, A, G. It is built by the controller and solved here, so each can be tested on its own.
Any qpsolvers backend can solve it; ``piqp`` has a fast path that sets the problem up once
and afterwards only refreshes the values (the sparsity pattern never changes between SQP
iterations), optionally with piqp's multistage KKT solver.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import sparse

from ..errors import UprightError


@dataclass(frozen=True)
class QP:
    """P (n, n) symmetric PSD, c (n,), A (m_eq, n), b (m_eq,), G (m_in, n), h (m_in,),
    lb, ub (n,) (±inf where unbounded)."""

    P: sparse.csc_matrix
    c: np.ndarray
    A: sparse.csc_matrix
    b: np.ndarray
    G: sparse.csc_matrix
    h: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    def objective(self, z: np.ndarray) -> float:
        return float(0.5 * z @ (self.P @ z) + self.c @ z)

    def violation(self, z: np.ndarray) -> float:
        """Largest violation of any constraint at z."""
        parts = [np.abs(self.A @ z - self.b), np.maximum(self.h - self.G @ z, 0),
                 np.maximum(self.lb - z, 0), np.maximum(z - self.ub, 0)]
        return float(max((p.max(initial=0.0) for p in parts)))


@dataclass(frozen=True)
class QPSolution:
    """x is None when the solver failed; status is the solver's own word for what happened."""

    x: np.ndarray | None
    status: str
    iterations: int
    solve_time: float  # [s]
    resolves: int = 0  # an active-set solver's solves after its first (rows added)
    fallback: bool = False  # solved by the fallback solver after the first one failed

    @property
    def success(self) -> bool:
        return self.x is not None


#: Largest stage (variables per node) for which piqp's multistage KKT solver is the faster.
MULTISTAGE_MAX_STAGE = 64


class PiqpSolver:
    """piqp, set up once and then updated in place (same sparsity pattern every call).

    kkt: "sparse_ldlt" (general), "sparse_multistage" (exploits the stage-by-stage block
    structure of an optimal-control QP whose variables and rows are ordered by stage) or
    "auto": multistage when stages have at most :data:`MULTISTAGE_MAX_STAGE` variables.
    Measured here on first-iteration QPs: multistage takes 40–60 % of ldlt's time for stages of
    37–54 variables (every mode of the bottle and cups, robust arch) and 180 % for 86 (full
    arch with its contact forces). A fixed rule, not a timing, keeps runs reproducible.
    """

    name = "piqp"

    def __init__(self, tolerance: float = 1e-7, kkt: str = "sparse_multistage", max_iter: int = 100, stages: int = 21):
        import piqp

        self._piqp, self.tolerance, self.kkt, self.max_iter = piqp, tolerance, kkt, max_iter
        self.stages = stages
        self._solver = None
        self._shape = None

    def _new(self, qp: QP):
        s = self._piqp.SparseSolver()
        s.settings.eps_abs = self.tolerance
        s.settings.eps_rel = self.tolerance * 1e-2
        s.settings.max_iter = self.max_iter
        # residual tests alone decide convergence: the duality-gap test costs an extra
        # iteration (about 0.3 ms here) without changing the step the SQP takes
        s.settings.check_duality_gap = False
        s.settings.kkt_solver = getattr(self._piqp.KKTSolver, self.kkt)
        s.settings.preconditioner_reuse_on_update = True  # same problem family every update
        s.setup(qp.P, qp.c, qp.A, qp.b, qp.G, qp.h, np.full(len(qp.h), np.inf), qp.lb, qp.ub)
        return s

    def __init_kkt(self, qp: QP) -> None:
        stage = qp.P.shape[0] / max(1, self.stages)
        self.kkt = "sparse_multistage" if stage <= MULTISTAGE_MAX_STAGE else "sparse_ldlt"

    def solve(self, qp: QP) -> QPSolution:
        if self.kkt == "auto":
            self.__init_kkt(qp)
        t0 = time.perf_counter()
        shape = (qp.P.nnz, qp.A.nnz, qp.G.nnz, qp.A.shape, qp.G.shape)
        if self._solver is None or shape != self._shape:
            self._solver, self._shape = self._new(qp), shape
        else:
            self._solver.update(P=qp.P, c=qp.c, A=qp.A, b=qp.b, G=qp.G, h_l=qp.h, x_l=qp.lb, x_u=qp.ub)
        status = self._solver.solve()
        info = self._solver.result.info
        ok = status == self._piqp.PIQP_SOLVED
        x = np.array(self._solver.result.x) if ok else None
        if not ok:
            self._solver = None  # start clean next time
        return QPSolution(x, str(status).split(".")[-1], int(info.iter), time.perf_counter() - t0)


#: Accuracy settings per qpsolvers backend so every backend reaches the same optimum.
_SETTINGS = {
    "osqp": dict(eps_abs=1e-7, eps_rel=1e-7, max_iter=20_000, polish=True, polish_refine_iter=10, verbose=False),
    "proxqp": dict(eps_abs=1e-9, backend="sparse"),
    "clarabel": dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10),
    "piqp": dict(eps_abs=1e-9, eps_rel=1e-10),
    "highs": {},
}


class QpsolversSolver:
    """Any backend of qpsolvers, solved from scratch each call. Finite bounds become rows."""

    def __init__(self, name: str):
        import qpsolvers

        if name not in qpsolvers.available_solvers:
            raise UprightError(f"QP solver '{name}' is not installed (available: {', '.join(qpsolvers.available_solvers)})")
        self.name = name
        self._qpsolvers = qpsolvers

    def solve(self, qp: QP) -> QPSolution:
        t0 = time.perf_counter()
        n = len(qp.c)
        eye = sparse.identity(n, format="csc")
        lo, hi = np.isfinite(qp.lb), np.isfinite(qp.ub)
        G = sparse.vstack([-qp.G, -eye[lo], eye[hi]], format="csc")
        h = np.concatenate([-qp.h, -qp.lb[lo], qp.ub[hi]])
        problem = self._qpsolvers.Problem(qp.P, qp.c, G, h, qp.A, qp.b)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                sol = self._qpsolvers.solve_problem(problem, solver=self.name, **_SETTINGS.get(self.name, {}))
            except Exception as exc:  # a backend crash is a failed solve, never a dead controller
                return QPSolution(None, f"error: {exc}", 0, time.perf_counter() - t0)
        x = sol.x if sol.found else None
        iters = sol.extras.get("info").iter if hasattr(sol.extras.get("info", None), "iter") else 0
        return QPSolution(x, "solved" if sol.found else "failed", int(iters or 0), time.perf_counter() - t0)


def make_solver(name: str, tolerance: float = 1e-7, stages: int = 21):
    """``piqp`` (fast path, KKT solver chosen by stage size), ``piqp-ldlt`` / ``piqp-multistage``
    (fast path, fixed KKT solver), or any qpsolvers backend by name. ``stages``: N + 1."""
    if name == "piqp":
        return PiqpSolver(tolerance, "auto", stages=stages)
    if name == "piqp-ldlt":
        return PiqpSolver(tolerance, "sparse_ldlt")
    if name == "piqp-multistage":
        return PiqpSolver(tolerance, "sparse_multistage")
    return QpsolversSolver(name)


def bound_violation(lb: np.ndarray, ub: np.ndarray, z: np.ndarray, rtol: float) -> float:
    """How far z (n,) is outside ``lb ≤ z ≤ ub`` beyond ``rtol (1 + |bound|)`` at worst (≤ 0:
    within; infinite bounds are open)."""
    lo, hi = np.isfinite(lb), np.isfinite(ub)
    over = np.concatenate([(lb - z)[lo] - rtol * (1 + np.abs(lb[lo])), (z - ub)[hi] - rtol * (1 + np.abs(ub[hi]))])
    return float(over.max(initial=-1.0))
