"""piqp (docs/design.md §Solver backends): set up once, then only its values refreshed (the
sparsity pattern never changes between SQP iterations), optionally with piqp's multistage KKT
solver. Names: ``piqp`` (KKT solver chosen by stage size), ``piqp-ldlt``, ``piqp-multistage``."""

from __future__ import annotations

import time

import numpy as np

from ..qp import QP, QPSolution
from .base import QPSolver, SparseBackend

#: Largest stage (variables per node) for which piqp's multistage KKT solver is the faster.
MULTISTAGE_MAX_STAGE = 64


class PiqpSolver(QPSolver):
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


#: KKT solver of each name.
KKT = {"piqp": "auto", "piqp-ldlt": "sparse_ldlt", "piqp-multistage": "sparse_multistage"}


def solver(name: str, tolerance: float, stages: int = 21) -> PiqpSolver:
    """The piqp solver of a name in :data:`KKT`; ``stages``: N + 1 (only ``auto`` uses it)."""
    return PiqpSolver(tolerance, KKT[name], stages=stages) if KKT[name] == "auto" else PiqpSolver(tolerance, KKT[name])


class PiqpBackend(SparseBackend):
    """The sparse QP solved by piqp (``kkt`` as :data:`KKT` says for the name)."""

    name = "piqp"

    def __init__(self, problem, tolerance: float, variant: str = "piqp"):
        super().__init__(problem, tolerance, solver(variant, tolerance, stages=problem.N + 1))


BACKENDS = {name: (lambda problem, tolerance, name=name: PiqpBackend(problem, tolerance, name)) for name in KKT}
