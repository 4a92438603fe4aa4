"""Condensing: the horizon's QP with the states eliminated through the dynamics
(docs/design.md §Condensed QP and the active-set solver).

The QP's first equality rows are the initial state and the dynamics, ``dx_0 = b_0`` and
``dx_{k+1} - A dx_k - B du_k = b_k``, with A, B the same at every update (the triple
integrator of :mod:`.model`). So every step z of the QP is

    z = T w + d,

w the variables that are not states (jerks, forces, slacks, in z's order), T (nz, nw) constant
— identity on w, and on the states the map ``dX = Γ dU`` of the dynamics — and d (nz,) the
states the rows b_0, b_k alone give (zero on w). Substituting z leaves a dense QP in w:

    min ½ wᵀ H w + fᵀ w   s.t.  lo ≤ C w ≤ hi,

H = Tᵀ P T, f = Tᵀ (P d + c), and C's rows: the remaining equalities (lo = hi), the
inequalities G z ≥ h, and the bounds lb ≤ z ≤ ub of the states (a bound on a w variable is a
row of the identity). Rows are numbered the same at every update, so an active set carries
over from one update to the next.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse



@dataclass(frozen=True)
class CondensedQP:
    """min ½ wᵀ H w + fᵀ w  s.t.  lo ≤ C w ≤ hi, rows ``eq`` with lo = hi.

    H (nw, nw), f (nw,), C (m, nw) dense; lo, hi (m,) (±inf where one side is open);
    eq: boolean (m,); d (nz,): z = T w + d; partner (m,): for the two rows of a band
    ``|g| ≤ s``, each the other's index (−1 for other rows): a step that moves g across zero
    trades one for the other, so an active-set solver takes both or neither."""

    H: np.ndarray
    f: np.ndarray
    C: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    eq: np.ndarray
    d: np.ndarray
    partner: np.ndarray | None = None


class Condenser:
    """The condensed QP of a :class:`~.problem.Transcription` built directly from its blocks.

    The dynamics are ``A = A3 ⊗ I``, ``B = b3 ⊗ I`` (the scalar triple integrator on every
    joint), so ``dx_k = Σ_{j<k} (g_{k-1-j} ⊗ I) du_j`` with ``g_m = A3^m b3`` (3,): a state
    row's coefficients on the jerks are its Jacobian folded with the 3-vectors g, and the
    Hessian's jerk block is ``Σ_k Σ_ab g g ⊗ P_k^{ab}`` over the 3 × 3 blocks of each node's
    state Hessian P_k — no (nz × nw) product is ever formed. The columns of forces and slacks,
    the non-state Hessian and the state-bound rows are constant and built once.
    Rows of C: the equality blocks' rows (numbered as the QP's A, after the dynamics), the
    inequality rows (as G), the state bounds of nodes 1…N, then the bounds of the jerks and
    slacks.
    """

    def __init__(self, tr):
        self.tr = tr
        L, nq = tr.layout, tr.nq
        self.L, self.nq, self.nx = L, nq, 3 * nq
        N = L.N
        # w = [all jerks, all forces, all slacks]: the jerks first, so their columns are a slice
        self.free = np.r_[L.iu.ravel(), L.if_.ravel(), L.is_.ravel()].astype(int)
        self.nw = len(self.free)
        self.nu = N * nq
        self.ucols = slice(0, self.nu)
        s_cols = self.nu + L.if_.size + np.arange(L.is_.size)
        # g_m for m = 0 … N-1 and the fold matrix Gk (N+1, 3, N): Gk[k, :, j] = g_{k-1-j}, j < k
        A3 = tr.A[:: nq, :: nq]
        b3 = tr.B[:: nq, 0]
        g = np.empty((N, 3))
        g[0] = b3
        for m in range(1, N):
            g[m] = A3 @ g[m - 1]
        Gk = np.zeros((N + 1, 3, N))
        for k in range(1, N + 1):
            Gk[k, :, :k] = g[k - 1 :: -1].T
        self.Gk = Gk
        self._O = np.einsum("kai,kbj->kabij", Gk, Gk).reshape((N + 1) * 9, N * N)  # (k a b, i j)
        self._O00 = self._O.reshape(N + 1, 9, N * N)[:, 0].copy()  # a = b = 0: the q blocks
        self._H_fixed = None
        # constant pieces: the Hessian on w without the states, the rows' w columns
        P = tr.pat_P
        vals = P.values.copy()
        vals[tr.objective.sl_Px] = 0.0
        self.P_ww = _dense(P, vals)[np.ix_(self.free, self.free)]
        self.G_w = self._const_rows(tr.pat_G, equality=False)
        self.A_w = self._const_rows(tr.pat_A, equality=True)
        self.eq_rows = np.setdiff1d(np.arange(L.m_eq), np.r_[np.arange(self.nx), (L.row_dyn[:, None] + np.arange(self.nx)).ravel()])
        self.A_w = self.A_w[self.eq_rows]
        # state bounds of nodes 1…N: rows g ⊗ I on the jerks (constant)
        Cb = np.zeros((N, self.nx, self.nw))
        for k in range(1, N + 1):
            Cb[k - 1][:, self.ucols] = np.kron(Gk[k], np.eye(nq))
        self.C_bx = Cb.reshape(N * self.nx, self.nw)
        w_bounded = np.r_[np.arange(self.nu), s_cols]
        C_bw = np.zeros((len(w_bounded), self.nw))
        C_bw[np.arange(len(w_bounded)), w_bounded] = 1.0
        # C, filled once with its constant parts; each update rewrites the rows' jerk columns
        self.m_eq, self.m_in = len(self.eq_rows), L.m_in
        self.eq_index = np.full(L.m_eq, -1)
        self.eq_index[self.eq_rows] = np.arange(self.m_eq)
        self._C = np.vstack([self.A_w, self.G_w, self.C_bx, C_bw])
        self.partner = np.full(len(self._C), -1)
        for i, blk in enumerate(tr.blocks):
            if blk.kind == "band":
                rows = self.m_eq + (L.rows[i][L.nodes(blk)][:, None] + np.arange(blk.rows)).ravel()
                self.partner[rows], self.partner[rows + blk.rows] = rows + blk.rows, rows
        # no block has jerk columns in A or G, so the rows' jerk columns are exactly the folded
        # state Jacobians, written afresh every update (rows of blocks without state stay zero)
        if self._C[: self.m_eq + self.m_in, self.ucols].any():
            raise NotImplementedError("condensing: a constraint block with jerk columns")

    def _const_rows(self, pattern, equality: bool) -> np.ndarray:
        """A pattern's matrix (A's if ``equality``, else G's) with the blocks' state-column
        values zeroed, dense on w's columns."""
        vals = pattern.values.copy()
        for blk, s in zip(self.tr.blocks, self.tr._state_slices):
            if s is not None and (blk.kind == "equality") == equality:
                vals[s] = 0.0
        M = _dense(pattern, vals)
        return M[:, self.free] if M.shape[0] else np.zeros((0, self.nw))

    def offset(self, b0: np.ndarray, b_dyn: np.ndarray) -> np.ndarray:
        """d_k (N+1, nx): the states the initial-state rows b0 (nx,) and dynamics rows b_dyn
        (N, nx) give with w = 0."""
        A = self.tr.A
        d = np.empty((self.L.N + 1, self.nx))
        d[0] = b0
        for k in range(self.L.N):
            d[k + 1] = A @ d[k] + b_dyn[k]
        return d

    def fold(self, J: np.ndarray, nodes: np.ndarray, state: str) -> np.ndarray:
        """Jerk coefficients (n, r, N nq) of rows with state Jacobians J (n, r, nx or nq) at nodes."""
        n, r = J.shape[:2]
        if state == "x":
            out = np.einsum("kaj,krap->krjp", self.Gk[nodes], J.reshape(n, r, 3, self.nq))
        else:
            out = np.einsum("kj,krp->krjp", self.Gk[nodes, 0], J)
        return out.reshape(n, r, -1)

    def state_hessians(self) -> np.ndarray:
        """Px (N+1, nx, nx): each node's state block of the Hessian, as the objective's model
        just wrote it (the q block alone varies without least-squares rows)."""
        tr, L, nq = self.tr, self.L, self.nq
        ob = tr.objective
        vals = tr.pat_P.values[ob.sl_Px]
        if ob.least_squares:
            return vals.reshape(L.N + 1, self.nx, self.nx)
        Px = np.zeros((L.N + 1, self.nx, self.nx))
        Px[:, :nq, :nq] = vals.reshape(L.N + 1, nq, nq)
        Px[:, nq:, nq:] = np.diag(ob.Px_diag[nq:])
        return Px

    def assemble(self, p, x_hat) -> tuple[CondensedQP, float]:
        """The condensed QP at a linearisation point, and the constant its objective omits
        (``½ zᵀPz + cᵀz = ½ wᵀHw + fᵀw + const``), from the same block rows and step bounds
        as :meth:`~.problem.Transcription._assemble`."""
        tr, L, nq = self.tr, self.L, self.nq
        c = tr.objective.model(p, tr.pat_P.values)
        Px = self.state_hessians()
        d = self.offset(x_hat - p.X[0], -tr._dynamics_defect(p.X, p.U))
        # objective: f = c_w + Γᵀ (Px d + c_x), const = ½ dᵀ Px d + c_xᵀ d
        cx = c[L.ix]
        v = np.einsum("kab,kb->ka", Px, d) + cx
        f = c[self.free]
        f[self.ucols] += np.einsum("kaj,kap->jp", self.Gk, v.reshape(L.N + 1, 3, nq)).ravel()
        const = float(0.5 * np.einsum("ka,kab,kb->", d, Px, d) + np.sum(cx * d))
        H = self.hessian(Px)
        # rows: the jerk columns of the equality and inequality rows, rewritten
        C = self._C
        Ce, Ci = C[: self.m_eq], C[self.m_eq : self.m_eq + self.m_in]
        le, li = np.zeros(self.m_eq), np.zeros(self.m_in)
        for _, blk, nodes, rows, g, J, s in tr._block_rows(p):
            Jd = 0.0 if J is None else np.einsum("krc,kc->kr", J, d[nodes][:, : J.shape[2]]).ravel()
            coef = None if J is None else self.fold(J, nodes, blk.state).reshape(len(rows), -1)
            if blk.kind == "equality":
                r = self.eq_index[rows]
                le[r] = -g.ravel() - Jd
                if coef is not None:
                    Ce[r, self.ucols] = coef
                continue
            li[rows] = -(g + s).ravel() - Jd
            if coef is not None:
                Ci[rows, self.ucols] = coef
            if blk.kind == "band":
                li[rows + blk.rows] = -(-g + s).ravel() + Jd
                if coef is not None:
                    Ci[rows + blk.rows, self.ucols] = -coef
        # bounds: states of nodes 1…N, then jerks and slacks
        lb, ub = tr._step_bounds(p)
        lo = np.concatenate([le, li, (lb[L.ix[1:]] - d[1:]).ravel(), lb[L.iu].ravel(), lb[L.is_].ravel()])
        hi = np.concatenate([le, np.full(self.m_in, np.inf), (ub[L.ix[1:]] - d[1:]).ravel(), ub[L.iu].ravel(),
                             ub[L.is_].ravel()])
        eq = np.zeros(len(lo), bool)
        eq[: self.m_eq] = True
        z_d = np.zeros(L.nz)
        z_d[L.ix] = d
        return CondensedQP(H, f, C, lo, hi, eq, z_d, self.partner), const

    def expand(self, w: np.ndarray, d: np.ndarray) -> np.ndarray:
        """The full step z (nz,) of w (nw,): w on its entries, Γ w + d on the states."""
        z = d.copy()
        z[self.free] = w
        dX = np.einsum("kaj,jp->kap", self.Gk, w[self.ucols].reshape(-1, self.nq)).reshape(self.L.N + 1, self.nx)
        z[self.L.ix] += dX
        return z

    def hessian(self, Px: np.ndarray) -> np.ndarray:
        """H (nw, nw) from the state Hessians Px (N+1, nx, nx):
        ``H_uu[(i,p),(j,q)] = Σ_{k,a,b} g[k,a,i] g[k,b,j] Px_k[(a,p),(b,q)]``, one matrix product
        with the constant outer products of the g's. Without least-squares rows only the q
        blocks (a = b = 0) vary: the rest of H is built once and the product is 9× smaller."""
        N, nq = self.L.N, self.nq
        if self.tr.objective.least_squares:
            H = self._full_hessian(Px)
        else:
            if self._H_fixed is None:  # the constant v, a blocks, once
                fixed = Px.copy()
                fixed[:, :nq, :nq] = 0.0
                self._H_fixed = self._full_hessian(fixed)
            H = self._H_fixed.copy()
            H[self.ucols, self.ucols] += self._kron_sum(self._O00, Px[:, :nq, :nq].reshape(N + 1, nq * nq))
        return 0.5 * (H + H.T)

    def _kron_sum(self, O: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Σ_rows O[row, (i, j)] P[row, (p, q)] arranged as the (N nq, N nq) block matrix."""
        N, nq = self.L.N, self.nq
        return (O.T @ P).reshape(N, N, nq, nq).transpose(0, 2, 1, 3).reshape(N * nq, N * nq)

    def _full_hessian(self, Px: np.ndarray) -> np.ndarray:
        """P_ww plus the jerk block of every 3 × 3 block of Px (not symmetrised)."""
        N, nq = self.L.N, self.nq
        Pab = Px.reshape(N + 1, 3, nq, 3, nq).transpose(0, 1, 3, 2, 4).reshape(-1, nq * nq)
        H = self.P_ww.copy()
        H[self.ucols, self.ucols] += self._kron_sum(self._O, Pab)
        return H


def _dense(pattern, values) -> np.ndarray:
    """A pattern's matrix, dense, with other values (in the pattern's registration order)."""
    return sparse.csc_matrix((values[pattern.order], pattern.indices, pattern.indptr), shape=pattern.shape).toarray()


@dataclass(frozen=True)
class CondensedStep:
    """A condensed QP as the controller sees it: the objective of a full step z and the
    safety check of a solution, with the rules of :func:`~.controller.unsafe_solution` applied
    to the rows of C (the robot's limits among them)."""

    q: CondensedQP
    const: float
    free: np.ndarray

    def objective(self, z: np.ndarray) -> float:
        w = z[self.free]
        return float(0.5 * w @ (self.q.H @ w) + self.q.f @ w + self.const)

    def unsafe(self, z: np.ndarray, tolerance: float) -> str:
        if not np.all(np.isfinite(z)):
            return "rejected: solution not finite"
        w = z[self.free]
        rtol = max(1e-6, 10 * tolerance)
        Cw = self.q.C @ w
        wmax = float(np.abs(w).max(initial=0.0))
        lo, hi = self.q.lo, self.q.hi
        with np.errstate(invalid="ignore"):
            over = np.maximum(np.where(np.isfinite(lo), lo - Cw - rtol * (1 + np.abs(lo) + wmax), -1.0),
                              np.where(np.isfinite(hi), Cw - hi - rtol * (1 + np.abs(hi) + wmax), -1.0))
        worst = float(np.concatenate([over, [-1.0]]).max())
        if not np.isfinite(worst) or worst > 0:
            return f"rejected: solution breaks a constraint row or limit by {worst:.3g}"
        return ""

    def non_finite(self) -> str:
        """Which part holds NaN or ±inf where only finite numbers make sense ("" if none)."""
        q = self.q
        for name in ("H", "f", "C", "d"):
            if not np.all(np.isfinite(getattr(q, name))):
                return name
        if np.isnan(q.lo).any() or np.isnan(q.hi).any():
            return "lo/hi"
        return ""
