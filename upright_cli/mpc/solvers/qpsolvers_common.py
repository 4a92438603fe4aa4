"""A backend of qpsolvers solved from scratch each call (docs/design.md §Solver backends): the
part the clarabel, osqp and proxsuite modules share; each module gives its settings."""

from __future__ import annotations

import time
import warnings

import numpy as np
from scipy import sparse

from ...errors import UprightError
from ..qp import QP, QPSolution
from .base import QPSolver, SparseBackend


class QpsolversSolver(QPSolver):
    """Any backend of qpsolvers by its qpsolvers name, with its accuracy ``settings`` (each
    backend's chosen so that every one reaches the same optimum). Finite bounds become rows."""

    def __init__(self, name: str, settings: dict | None = None):
        import qpsolvers

        if name not in qpsolvers.available_solvers:
            raise UprightError(f"QP solver '{name}' is not installed (available: {', '.join(qpsolvers.available_solvers)})")
        self.name, self.settings = name, dict(settings or {})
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
                sol = self._qpsolvers.solve_problem(problem, solver=self.name, **self.settings)
            except Exception as exc:  # a backend crash is a failed solve, never a dead controller
                return QPSolution(None, f"error: {exc}", 0, time.perf_counter() - t0)
        x = sol.x if sol.found else None
        iters = sol.extras.get("info").iter if hasattr(sol.extras.get("info", None), "iter") else 0
        return QPSolution(x, "solved" if sol.found else "failed", int(iters or 0), time.perf_counter() - t0)


def backends(name: str, settings: dict) -> dict:
    """The registry entry of the qpsolvers backend ``name``: its settings are its accuracy, so
    the configuration's tolerance is not passed on."""
    return {name: lambda problem, tolerance: SparseBackend(problem, tolerance, QpsolversSolver(name, settings))}
