"""What every QP backend of the controller is (docs/design.md §Solver backends).

A :class:`Backend` takes the SQP step of one :class:`~..problem.Transcription` at a
linearisation point: it builds the QP it solves (the sparse QP, or the condensed one), refuses
non-finite data, solves it and says how long each part took. A :class:`QPSolver` solves a
sparse :class:`~..qp.QP` alone (tests and fallbacks use them directly); :class:`SparseBackend`
is a backend made of one.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from typing import ClassVar, NamedTuple

import numpy as np

from ..qp import QP, QPSolution


def single_blas_thread() -> None:
    """Keep this process's BLAS (numpy's and scipy's) to one thread from here on."""
    import scipy.linalg  # noqa: F401 (loaded first: threadpoolctl limits the libraries loaded)
    import threadpoolctl

    threadpoolctl.threadpool_limits(1, user_api="blas")


def non_finite_data(qp: QP) -> str:
    """Which part of ``qp`` holds NaN or ±inf where only finite numbers make sense ("" if none;
    the bounds lb, ub may be infinite but not NaN). Solvers differ on such data — piqp drops a
    row whose bound is NaN and reports success — so it is never handed to one."""
    for name in ("c", "b", "h"):
        if not np.all(np.isfinite(getattr(qp, name))):
            return name
    for name in ("P", "A", "G"):
        if not np.all(np.isfinite(getattr(qp, name).data)):
            return name
    for name in ("lb", "ub"):
        if np.isnan(getattr(qp, name)).any():
            return name
    return ""


class QPSolver(ABC):
    """A solver of sparse QPs: ``solve(qp)`` never raises on a failed solve (the solution says)."""

    name: str

    @abstractmethod
    def solve(self, qp: QP) -> QPSolution: ...


class Step(NamedTuple):
    """One SQP step as a backend solved it.

    problem: what was solved — a :class:`~..qp.QP` or a :class:`~..condensing.CondensedStep`;
        both give the step's ``objective`` and the controller checks the solution against it
    solution: the step z (nz,) or None, and the solver's word on it
    t_assemble, t_solve: wall time of building and of solving the QP [s]
    """

    problem: object
    solution: QPSolution
    t_assemble: float
    t_solve: float


def rejected(what: str) -> QPSolution:
    """The solution of a QP that was not handed to a solver: its data ``what`` is not finite."""
    return QPSolution(None, f"rejected: QP data '{what}' not finite", 0, 0.0)


class Backend(ABC):
    """The QP solver of one transcription's SQP steps, chosen by name from the registry
    (:data:`upright_cli.mpc.solvers.BACKENDS`).

    problem: the :class:`~..problem.Transcription`; tolerance: the configuration's QP tolerance.
    condenser: the :class:`~..condensing.Condenser` when the backend solves the condensed QP.
    """

    name: ClassVar[str]
    condenser = None

    def __init__(self, problem, tolerance: float):
        self.problem, self.tolerance = problem, tolerance

    @abstractmethod
    def step(self, p, x_hat: np.ndarray) -> Step:
        """The SQP step at the point p from the measured state x_hat (3 nq,)."""

    @abstractmethod
    def warm_up(self, p, x_hat: np.ndarray) -> None:
        """Pay the one-off costs (set-up, sparsity analysis, a cold active set) on the QP at p."""


class SparseBackend(Backend):
    """The transcription's sparse QP solved by one :class:`QPSolver` (``solver``)."""

    def __init__(self, problem, tolerance: float, solver: QPSolver):
        super().__init__(problem, tolerance)
        self.solver = solver

    def step(self, p, x_hat):
        t0 = time.perf_counter()
        qp = self.problem.assemble(p, x_hat)
        t1 = time.perf_counter()
        bad = non_finite_data(qp)  # a non-finite measurement or obstacle prediction: nothing to solve
        sol = rejected(bad) if bad else self.solver.solve(qp)
        return Step(qp, sol, t1 - t0, time.perf_counter() - t1)

    def warm_up(self, p, x_hat):
        self.solver.solve(self.problem.assemble(p, x_hat))
