"""The condensed QP solved by daqp, a dual active-set solver, warm-started from the previous
update's active set (docs/design.md §Condensed QP and the active-set solver); the sparse QP
solved by piqp where daqp fails. Name: ``daqp``.

With H = RᵀR (Cholesky) and u = R⁻ᵀ f, the substitution v = R w + u turns the condensed QP
into a least-distance problem,

    min ½ |v|²   s.t.  lo + M u ≤ M v ≤ hi + M u,   M = C R⁻¹,

which daqp solves with an identity Hessian (``H=None``): the triangular solves for M are
BLAS's, and only for the rows handed to daqp. H is block diagonal (the jerks, then the forces
and slacks: ``CondensedQP.H_blocks``), so R is too: each block is factored on its own, and the
constant one once.

The rows handed to daqp are *screened*: the equalities, the rows active in the previous
solution (warm-started at the same bound), the rows active or broken at the current iterate
(w = 0) and, for a band ``|g| ≤ s``, both of its rows. The solution is then checked against
every row of the QP; any row it violates by more than ``tolerance (1 + |bound|)`` is added and
the problem re-solved, at most ``max_resolves`` times (``cold_resolves`` for a solve without an
active set to start from: the warm-up's, or the first after a failure, which may need 4–5 where a
warm one needs at most 3). The working set also keeps the rows that were within ``near`` of a
bound in the previous solution: rows about to become active (the wedge's robust rollout: 136
re-solves in 200 updates without them, 19 with). So what is returned is the optimum of
the whole QP, to that tolerance, or a failure (the controller then solves the sparse QP with
its fallback).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
from scipy.linalg import blas, lapack

from ..condensing import CondensedQP, CondensedStep, Condenser
from ..qp import QPSolution
from . import piqp
from .base import Backend, Step, rejected, single_blas_thread


@dataclass(frozen=True)
class ActiveSetResult:
    """w (nw,) or None; status; iterations (daqp's, summed); resolves: solves after the
    first; rows: rows handed to daqp in the last solve; solve_time [s]; Cw: every row at w."""

    w: np.ndarray | None
    status: str
    iterations: int
    resolves: int
    rows: int
    solve_time: float
    Cw: np.ndarray | None = None  # C w (m,), as verified


class ActiveSetSolver:
    """daqp on condensed QPs, screened and verified (see the module docstring)."""

    name = "daqp"

    def __init__(self, tolerance: float = 1e-9, max_resolves: int = 3, iter_limit: int = 2000, near: float = 1e-3,
                 cold_resolves: int = 10):
        import daqp

        self._daqp = daqp
        self.tolerance, self.max_resolves, self.iter_limit, self.near = tolerance, max_resolves, iter_limit, near
        self.cold_resolves = cold_resolves
        self._active: np.ndarray | None = None  # rows active in the last solution (bool, m)
        self._close: np.ndarray | None = None  # rows inactive in it but within `near` of a bound (bool, m)
        self._lower: np.ndarray | None = None  # ... at their lower bound
        self._factors: dict = {}  # Cholesky factors of H's blocks, by the block's id (constant ones recur)

    def reset(self) -> None:
        """Forget the active set (the next solve starts cold)."""
        self._active = None

    def solve(self, q: CondensedQP) -> ActiveSetResult:
        t0 = time.perf_counter()
        m, n = q.C.shape
        try:
            R = _BlockCholesky(q.H_blocks, self._factors)
        except np.linalg.LinAlgError:
            return ActiveSetResult(None, "daqp: Hessian not positive definite", 0, 0, 0, time.perf_counter() - t0)
        self._factors = R.factors
        u = R.solve_t(q.f)
        work = q.eq | (np.minimum(-q.lo, q.hi) <= 0.0)  # equalities, rows active or broken at w = 0
        warm = self._active is not None and len(self._active) == m
        limit = self.max_resolves if warm else self.cold_resolves
        active, lower = (self._active, self._lower) if warm else (np.zeros(m, bool), np.zeros(m, bool))
        if warm:
            work |= self._close
        work = _with_partners(work | active, q.partner)
        tol_lo = self.tolerance * (1.0 + np.abs(q.lo))  # infinite for an open side, which then cannot break
        tol_hi = self.tolerance * (1.0 + np.abs(q.hi))
        iterations, resolves = 0, 0
        rows, M = np.zeros(0, int), np.zeros((0, n))
        while True:
            # C R⁻¹ of the working rows: a re-solve adds rows, so only theirs are computed
            more = np.flatnonzero(work & ~_mask(rows, m))
            if len(more):
                rows, M = np.concatenate([rows, more]), np.vstack([M, R.right_inverse(q.C.take(more))])
            shift = M @ u
            sense = np.where(q.eq[rows], 5, 0).astype(np.int32)
            if warm:  # warm start: the active rows at the same bound (daqp: 1 active, 2 lower)
                act = active[rows] & ~q.eq[rows]
                sense[act] = np.where(lower[rows][act], 3, 1)
            v, _, flag, info = self._daqp.solve(None, None, M, q.hi[rows] + shift, q.lo[rows] + shift, sense,
                                                iter_limit=self.iter_limit, primal_tol=self.tolerance)
            iterations += int(info["iterations"])
            w = R.solve(v - u) if flag == 1 else None
            if w is None or not np.all(np.isfinite(w)):
                if warm:  # a warm active set daqp could not use (degenerate rows): once more, cold
                    warm = False
                    continue
                self._active = None
                why = f"exit flag {flag}" if flag != 1 else "solution not finite"
                return ActiveSetResult(None, f"daqp: {why}", iterations, resolves, len(rows), time.perf_counter() - t0)
            lam = info["lam"]
            active, lower = np.zeros(m, bool), np.zeros(m, bool)
            active[rows[lam != 0]] = True
            lower[rows[lam < 0]] = True
            warm = True
            Cw = q.C.dot(w)
            violated = ~(((q.lo - Cw) <= tol_lo) & ((Cw - q.hi) <= tol_hi))  # NaN counts as violated
            if not violated.any():
                self._active, self._lower = active, lower
                self._close = ~active & ((Cw - q.lo <= self.near) | (q.hi - Cw <= self.near))
                return ActiveSetResult(w, "solved", iterations, resolves, len(rows), time.perf_counter() - t0, Cw)
            if resolves >= limit:
                self._active = None
                return ActiveSetResult(None, f"daqp: rows still violated after {resolves} re-solves", iterations,
                                       resolves, len(rows), time.perf_counter() - t0)
            work = _with_partners(work | violated, q.partner)
            resolves += 1


def _mask(rows: np.ndarray, m: int) -> np.ndarray:
    """The rows (indices) as a boolean mask of m."""
    out = np.zeros(m, bool)
    out[rows] = True
    return out


def _with_partners(work: np.ndarray, partner: np.ndarray | None) -> np.ndarray:
    """The rows ``work`` (bool, m, changed in place) and the other half of every band among them
    (``partner``: that half's row, −1 for a row of no band; None when the QP has no bands): a
    band's two rows go to daqp together or not at all."""
    if partner is not None:
        work[partner[work & (partner >= 0)]] = True
    return work


class _BlockCholesky:
    """H = RᵀR with H and R block diagonal (``blocks``: H's diagonal blocks), R upper
    triangular, each block factored on its own. LAPACK and BLAS are called directly: scipy's
    checked wrappers cost more than the work on these sizes. ``known``: factors from before,
    by the id of their block, reused for a block that is the same object (the constant block
    of the forces and slacks); ``factors`` keeps those of this H."""

    def __init__(self, blocks: tuple, known: dict | None = None):
        known = known or {}
        self.cuts, self.R, self.factors = [], [], {}
        start = 0
        for B in blocks:
            n = len(B)
            self.cuts.append((start, start + n))
            start += n
            hit = known.get(id(B))
            if hit is not None and hit[0] is B:
                R = hit[1]
            else:
                # B is symmetric: its transpose is the Fortran-ordered array LAPACK takes, uncopied
                R, info = lapack.dpotrf(B.T, lower=0, clean=1)
                if info != 0:
                    raise np.linalg.LinAlgError("not positive definite")
            self.R.append(R)
            self.factors[id(B)] = (B, R)

    def solve_t(self, f: np.ndarray) -> np.ndarray:
        """R⁻ᵀ f (n,)."""
        return np.concatenate([blas.dtrsv(R, f[a:b], trans=1) for R, (a, b) in zip(self.R, self.cuts)])

    def solve(self, v: np.ndarray) -> np.ndarray:
        """R⁻¹ v (n,)."""
        return np.concatenate([blas.dtrsv(R, v[a:b]) for R, (a, b) in zip(self.R, self.cuts)])

    def right_inverse(self, C: np.ndarray) -> np.ndarray:
        """C R⁻¹ (r, n): Rᵀ Y = Cᵀ solved for Y = (C R⁻¹)ᵀ, on Fortran-ordered views."""
        out = np.empty_like(C)
        for R, (a, b) in zip(self.R, self.cuts):
            out[:, a:b] = blas.dtrsm(1.0, R, np.asfortranarray(C[:, a:b].T), side=0, lower=0, trans_a=1, overwrite_b=1).T
        return out


class DaqpBackend(Backend):
    """The condensed QP (:class:`~..condensing.Condenser`) solved by :class:`ActiveSetSolver`;
    where it fails, the sparse QP by piqp (the solution then says ``fallback``)."""

    name = "daqp"

    def __init__(self, problem, tolerance: float):
        super().__init__(problem, tolerance)
        # its dense algebra is on matrices of a few hundred: BLAS threads only contend (on 2
        # cores: medians 3x, spikes to 100 ms), so the process keeps to one from here on —
        # the condenser's constants included, whose last bits would otherwise depend on how
        # many threads BLAS started with
        single_blas_thread()
        self.condenser = Condenser(problem)
        self.active_set = ActiveSetSolver()
        self.fallback = piqp.solver("piqp", tolerance, stages=problem.N + 1)

    def step(self, p, x_hat):
        """The condensed step; on daqp's failure the sparse QP with piqp. ``problem`` is the
        :class:`~..condensing.CondensedStep` or the :class:`~..qp.QP`, whichever was solved."""
        cd = self.condenser
        t0 = time.perf_counter()
        cq, const = cd.assemble(p, x_hat)
        problem = CondensedStep(cq, const, cd.free, cd.m_eq + cd.m_in)
        t1 = time.perf_counter()
        bad = problem.non_finite()
        if bad:
            return Step(problem, rejected(bad), t1 - t0, 0.0)
        r = self.active_set.solve(cq)
        if r.w is not None:
            problem = dataclasses.replace(problem, known=(r.w, r.Cw, self.active_set.tolerance))
            sol = QPSolution(cd.expand(r.w, cq.d), "solved", r.iterations, r.solve_time, r.resolves)
            return Step(problem, sol, t1 - t0, time.perf_counter() - t1)
        qp = self.problem.assemble(p, x_hat)
        sol = self.fallback.solve(qp)
        sol = QPSolution(sol.x, f"{sol.status} (fallback: {r.status})", sol.iterations, sol.solve_time, r.resolves, True)
        return Step(qp, sol, t1 - t0, time.perf_counter() - t1)

    def warm_up(self, p, x_hat):
        self.fallback.solve(self.problem.assemble(p, x_hat))
        self.step(p, x_hat)  # the cold active-set solve, whose active set warm-starts update 0


BACKENDS = {"daqp": DaqpBackend}
