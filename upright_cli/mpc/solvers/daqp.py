"""The condensed QP solved by daqp, a dual active-set solver, warm-started from the previous
update's active set (docs/design.md §Condensed QP and the active-set solver); the sparse QP
solved by piqp where daqp fails. Name: ``daqp``.

With H = RᵀR (Cholesky) and u = R⁻ᵀ f, the substitution v = R w + u turns the condensed QP
into a least-distance problem,

    min ½ |v|²   s.t.  lo + M u ≤ M v ≤ hi + M u,   M = C R⁻¹,

which daqp solves with an identity Hessian (``H=None``): the triangular solves for M are
BLAS's, and only for the rows handed to daqp. H is block diagonal (the jerks, then the forces
and slacks: ``CondensedQP.H_blocks``), so R is too: each block is factored on its own, and the
constant one once. Where a block is diagonal (the forces' and slacks' weights), a row of C
that bounds one of its entries, ``lo ≤ w_j ≤ hi``, is a bound of one entry of v,
``lo R_jj + u_j ≤ v_j ≤ hi R_jj + u_j``: those rows (the slacks' ``s ≥ 0``) are daqp's simple
bounds, on its first variables, with no dense row, no triangular solve and no LDL update of
their own. They are always handed over (they cost next to nothing), and in the robust modes
they are most of an active set: the slacks sit at zero.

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

import time
from dataclasses import dataclass
from functools import cached_property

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
        # daqp's sense of every row in the last solution (int32, m): 5 an equality, 1 active at
        # its upper bound, 3 at its lower, 0 inactive — how a warm start hands each row back
        self._sense: np.ndarray | None = None
        self._close: np.ndarray | None = None  # rows inactive in it but within `near` of a bound (bool, m)
        self._factors: dict = {}  # Cholesky factors of H's blocks, by the block's id (constant ones recur)
        self._simple = None  # (key, rows): :meth:`_simple_bounds` of the last structure
        self._cold = None  # (eq, senses): the senses of a cold start for the equality mask eq

    def reset(self) -> None:
        """Forget the active set (the next solve starts cold)."""
        self._sense = None

    def solve(self, q: CondensedQP) -> ActiveSetResult:
        t0 = time.perf_counter()
        m, n = q.C.shape
        try:
            R = _BlockCholesky(q.H_blocks, self._factors)
        except np.linalg.LinAlgError:
            return ActiveSetResult(None, "daqp: Hessian not positive definite", 0, 0, 0, time.perf_counter() - t0)
        self._factors = R.factors
        u = R.solve_t(q.f)
        srows, svars, perm, simple, scale = self._simple_bounds(q, R)
        if self._cold is None or self._cold[0] is not q.eq:  # the condenser's one mask, update after update
            self._cold = (q.eq, np.where(q.eq, 5, 0).astype(np.int32))
        cold = self._cold[1]  # the senses without an active set: equalities alone (never written)
        work = q.eq | (np.minimum(-q.lo, q.hi) <= 0.0) | simple  # equalities, rows active or broken at w = 0
        warm = self._sense is not None and len(self._sense) == m
        limit = self.max_resolves if warm else self.cold_resolves
        sense = self._sense if warm else cold
        if warm:
            work |= self._close | (sense != 0)
        work = _with_partners(work, q.partner)
        tol_lo = self.tolerance * (1.0 + np.abs(q.lo))  # infinite for an open side, which then cannot break
        tol_hi = self.tolerance * (1.0 + np.abs(q.hi))
        # the simple bounds lo ≤ w_j ≤ hi as bounds of v_j = R_jj w_j + u_j (R_jj > 0), first in daqp's order
        up = u[perm]
        s_lo, s_hi = q.lo[srows] * scale + u[svars], q.hi[srows] * scale + u[svars]
        iterations, resolves = 0, 0
        rows = np.flatnonzero(work & ~simple)  # the rows daqp takes whole
        M = R.right_inverse(q.C.take(rows))[:, perm]  # C R⁻¹ of the working rows, columns in daqp's order
        handed = np.concatenate([srows, rows])
        while True:
            shift = M @ up
            v, _, flag, info = self._daqp.solve(None, None, M, np.concatenate([s_hi, q.hi[rows] + shift]),
                                                np.concatenate([s_lo, q.lo[rows] + shift]),
                                                (sense if warm else cold)[handed], iter_limit=self.iter_limit,
                                                primal_tol=self.tolerance)
            iterations += int(info["iterations"])
            w = None
            if flag == 1:
                v_w = np.empty(n)
                v_w[perm] = v
                w = R.solve(v_w - u)
            if w is None or not np.all(np.isfinite(w)):
                if warm:  # a warm active set daqp could not use (degenerate rows): once more, cold
                    warm = False
                    continue
                self._sense = None
                why = f"exit flag {flag}" if flag != 1 else "solution not finite"
                return ActiveSetResult(None, f"daqp: {why}", iterations, resolves, len(handed), time.perf_counter() - t0)
            lam = info["lam"]
            sense = cold.copy()  # the rows active at this solution, at the bound of their multiplier's sign
            sense[handed] = np.maximum(cold[handed], np.where(lam < 0, 3, np.where(lam > 0, 1, 0)))
            warm = True
            Cw = q.C.dot(w)
            violated = ~(((q.lo - Cw) <= tol_lo) & ((Cw - q.hi) <= tol_hi))  # NaN counts as violated
            if not violated.any():
                self._sense = sense
                self._close = (sense == 0) & ((Cw - q.lo <= self.near) | (q.hi - Cw <= self.near))
                return ActiveSetResult(w, "solved", iterations, resolves, len(handed), time.perf_counter() - t0, Cw)
            if resolves >= limit:
                self._sense = None
                return ActiveSetResult(None, f"daqp: rows still violated after {resolves} re-solves", iterations,
                                       resolves, len(handed), time.perf_counter() - t0)
            # C R⁻¹ of the rows a re-solve adds: only theirs are computed
            more = np.flatnonzero(_with_partners(work | violated, q.partner) & ~work)
            work[more] = True
            rows = np.concatenate([rows, more])
            M = np.vstack([M, R.right_inverse(q.C.take(more))[:, perm]])
            handed = np.concatenate([srows, rows])
            resolves += 1

    def _simple_bounds(self, q: CondensedQP, R: "_BlockCholesky"):
        """The rows of C that bound one entry of w in a diagonal block of H (the slacks', with
        the forces' and slacks' block diag(rho_2, ...)): since v_j = R_jj w_j + u_j there, they are
        bounds of v_j alone, which daqp takes as simple bounds — on its first variables, without
        a dense row or the triangular solve of one (the slacks at zero: most of an active set).
        (rows (k,), their entries of w (k,), the order of v with those first (n,), the rows as a
        mask (m,), those entries' R_jj (k,)), made once per structure of C and factor of the
        diagonal blocks (the key holds the factors: no other array can take their ids)."""
        C = q.C
        key = (C.w_bounded, C.shape, R.diagonal_factors)
        old = self._simple[0] if self._simple is not None else None
        if old is None or old[0] is not key[0] or old[1] != key[1] or len(old[2]) != len(key[2]) or \
                any(a is not b for a, b in zip(old[2], key[2])):
            wb = C.w_bounded
            inside = R.in_diagonal[wb]
            srows = C.m_b + C.m_x + np.flatnonzero(inside)
            svars = wb[inside]
            rest = np.ones(C.shape[1], bool)
            rest[svars] = False
            mask = np.zeros(C.shape[0], bool)
            mask[srows] = True
            scale = np.concatenate([np.diagonal(R) for R in R.R])[svars]
            self._simple = (key, (srows, svars, np.r_[svars, np.flatnonzero(rest)], mask, scale))
        return self._simple[1]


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
        flags = []
        for B in blocks:
            n = len(B)
            self.cuts.append((start, start + n))
            start += n
            hit = known.get(id(B))
            if hit is not None and hit[0] is B:
                R, diagonal = hit[1], hit[2]
            else:
                # B is symmetric: its transpose is the Fortran-ordered array LAPACK takes, uncopied
                R, info = lapack.dpotrf(B.T, lower=0, clean=1)
                if info != 0:
                    raise np.linalg.LinAlgError("not positive definite")
                # the first row decides at once for the jerks' dense block, factored at every update
                diagonal = not B[0, 1:].any() and np.count_nonzero(B) == np.count_nonzero(np.diagonal(B))
            self.R.append(R)
            self.factors[id(B)] = (B, R, diagonal)
            flags.append(diagonal)
        self.diagonal_key = tuple(flags)  # which blocks are diagonal
        self.diagonal_factors = tuple(R for R, d in zip(self.R, flags) if d)

    @cached_property
    def in_diagonal(self) -> np.ndarray:
        """Whether each entry of w (n,) lies in a diagonal block of H."""
        return np.concatenate([np.full(b - a, d) for d, (a, b) in zip(self.diagonal_key, self.cuts)])

    def solve_t(self, f: np.ndarray) -> np.ndarray:
        """R⁻ᵀ f (n,)."""
        return np.concatenate([blas.dtrsv(R, f[a:b], trans=1) for R, (a, b) in zip(self.R, self.cuts)])

    def solve(self, v: np.ndarray) -> np.ndarray:
        """R⁻¹ v (n,)."""
        return np.concatenate([blas.dtrsv(R, v[a:b]) for R, (a, b) in zip(self.R, self.cuts)])

    def right_inverse(self, C: np.ndarray) -> np.ndarray:
        """C R⁻¹ (r, n): Rᵀ Y = Cᵀ solved for Y = (C R⁻¹)ᵀ, on Fortran-ordered views."""
        out = np.empty_like(C)
        if not len(C):
            return out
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
            problem = CondensedStep(cq, const, cd.free, problem.rows, (r.w, r.Cw, self.active_set.tolerance))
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
