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

from .qp import bound_violation


def state_change(Gk: np.ndarray, u: np.ndarray, nq: int) -> np.ndarray:
    """dX (N+1, 3 nq): the states' change the jerks u (N nq,) make, ``dX_k = Σ_j (g_{k-1-j} ⊗ I) u_j``,
    Gk (N+1, 3, N) the fold; one 2-D product ((N+1) 3 × N by N × nq: einsum's own loop is 10x
    slower here)."""
    N = Gk.shape[2]
    return (Gk.reshape(-1, N) @ u.reshape(N, nq)).reshape(N + 1, 3 * nq)


class CondensedRows:
    """The rows C (m, nw) of a condensed QP, kept in the structure the dynamics give them. In
    order:

    - the block rows (m_b): ``K_b w + J_i · dX_{node_i}``, K_b (m_b, nw) their constant part (the
      forces' and slacks' columns: zero on the jerks' first N nq, so ``K_b w`` is a product
      with ``K_w = K_b[:, N nq:]`` alone), J (m_b, nx) each row's state Jacobian at its
      node (zero for a row without state; a row on the q of ``x = [q, v, a]`` alone has zeros
      on v, a), node (m_b,);
    - the state bounds of nodes 1…N, every component: ``dX_k``;
    - the bounds of w's bounded entries (the jerks and slacks) ``w_bounded``: ``w[w_bounded]``;

    with ``dX_k = Σ_j (g_{k-1-j} ⊗ I) u_j`` and Gk (N+1, 3, N) the fold,
    ``Gk[k, :, j] = g_{k-1-j}`` (zero for j ≥ k). So a product with every row costs m_b nx + m,
    not m nw, and only the rows a solver asks for are ever made dense (:meth:`take`)."""

    def __init__(self, K_b: np.ndarray, K_w: np.ndarray, J: np.ndarray, node: np.ndarray, Gk: np.ndarray,
                 w_bounded: np.ndarray):
        self.K_b, self.K_w, self.J, self.node, self.Gk, self.w_bounded = K_b, K_w, J, node, Gk, w_bounded
        self.nq = J.shape[1] // 3
        self.N = Gk.shape[2]
        self.nu = self.N * self.nq
        self.m_b = len(J)
        self.m_x = self.N * 3 * self.nq
        self.shape = (self.m_b + self.m_x + len(w_bounded), K_b.shape[1])

    def __len__(self) -> int:
        return self.shape[0]

    def take(self, rows: np.ndarray) -> np.ndarray:
        """The dense rows ``C[rows]`` (len(rows), nw), rows ascending."""
        nq, nx = self.nq, 3 * self.nq
        if len(rows) > 1 and (rows[1:] < rows[:-1]).any():
            raise ValueError("CondensedRows.take: rows must be in ascending order")
        out = np.zeros((len(rows), self.shape[1]))
        i1, i2 = np.searchsorted(rows, (self.m_b, self.m_b + self.m_x))  # block rows | state bounds | w bounds
        if i1:
            r = rows[:i1]
            fold = np.matmul(self.Gk[self.node[r]].transpose(0, 2, 1), self.J[r].reshape(i1, 3, nq))  # (r, N, nq)
            out[:i1] = self.K_b[r]
            out[:i1, : self.nu] += fold.reshape(i1, self.nu)
        if i2 > i1:  # state bound (k, a, p): g_{k-1-j}[a] on every jerk j of joint p
            i = rows[i1:i2] - self.m_b
            k, c = i // nx + 1, i % nx
            block = out[i1:i2, : self.nu].reshape(-1, self.N, nq)  # a view: written in place
            block[np.arange(len(i)), :, c % nq] = self.Gk[k, c // nq]
        if len(rows) > i2:
            out[np.arange(i2, len(rows)), self.w_bounded[rows[i2:] - self.m_b - self.m_x]] = 1.0
        return out

    def dense(self) -> np.ndarray:
        """C (m, nw), dense."""
        return self.take(np.arange(self.shape[0]))

    def states(self, w: np.ndarray) -> np.ndarray:
        """dX (N+1, nx): the states' change a step w (nw,) makes (zero at node 0)."""
        return state_change(self.Gk, w[: self.nu], self.nq)

    def dot(self, w: np.ndarray, dX: np.ndarray | None = None) -> np.ndarray:
        """C w (m,), from dX = :meth:`states` (w) if already at hand."""
        dX = self.states(w) if dX is None else dX
        blocks = self.K_w @ w[self.nu :] + np.einsum("rc,rc->r", self.J, np.take(dX, self.node, axis=0))
        return np.concatenate([blocks, dX[1:].ravel(), w[self.w_bounded]])


@dataclass(frozen=True)
class CondensedQP:
    """min ½ wᵀ H w + fᵀ w  s.t.  lo ≤ C w ≤ hi, rows ``eq`` with lo = hi.

    H_blocks: the diagonal blocks of H, which is block diagonal (the jerks (N nq, N nq), then
    the forces and slacks: the jerks meet nothing else in the objective), so it factors block
    by block; f (nw,); C: :class:`CondensedRows` (m, nw) (or, for a reference, a dense array);
    lo, hi (m,) (±inf where one side is open); eq: boolean (m,); d (nz,): z = T w + d; partner
    (m,): for the two rows of a band ``|g| ≤ s``, each the other's index (−1 for other rows): a
    step that moves g across zero trades one for the other, so an active-set solver takes both
    or neither. lb, ub (nz,): the bounds of the full step z (the robot's limits among them), for
    checking a solution as the sparse QP's bounds are."""

    H_blocks: tuple
    f: np.ndarray
    C: CondensedRows
    lo: np.ndarray
    hi: np.ndarray
    eq: np.ndarray
    d: np.ndarray
    partner: np.ndarray | None = None
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None

    @property
    def H(self) -> np.ndarray:
        """H (nw, nw), dense."""
        from scipy.linalg import block_diag

        return block_diag(*self.H_blocks)

    def hessian_times(self, w: np.ndarray) -> np.ndarray:
        """H w (nw,), block by block."""
        out, i = [], 0
        for B in self.H_blocks:
            out.append(B @ w[i : i + len(B)])
            i += len(B)
        return np.concatenate(out)


class Condenser:
    """The condensed QP of a :class:`~.problem.Transcription` built directly from its blocks.

    The dynamics are ``A = A3 ⊗ I``, ``B = b3 ⊗ I`` (the scalar triple integrator on every
    joint), so ``dx_k = Γ_k u = Σ_{j<k} (g_{k-1-j} ⊗ I) u_j`` with ``g_m = A3^m b3`` (3,): a
    state row's coefficients on the jerks are its Jacobian folded with the 3-vectors g, and
    with each node's state Hessian ``diag(D) + F_kᵀ F_k`` (:meth:`~.objective.Objective.factored`)
    the jerk block of H is a constant plus ``Σ_k (F_k Γ_k)ᵀ (F_k Γ_k)`` — no (nz × nw) product
    is ever formed. The forces' and slacks' columns and Hessian are constant, built once.
    Rows of C (:class:`CondensedRows`): the equality blocks' rows (numbered as the QP's A, after
    the dynamics), the inequality rows (as G), the state bounds of nodes 1…N, then the bounds
    of the jerks and slacks.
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
        self.Gk, self._g = Gk, g
        powers = [np.eye(3)]
        for _ in range(N):
            powers.append(A3 @ powers[-1])
        # the model's rollout, ((N+1) 3, 3 + N) @ [x_0 (3, nq); U (N, nq)] = X ((N+1) 3, nq):
        # the powers A3^k beside the fold
        self._rollout = np.concatenate([np.reshape(powers, (-1, 3)), Gk.reshape(-1, N)], axis=1)
        self._GkT = np.ascontiguousarray(Gk.transpose(0, 2, 1)[:, None])  # (N+1, 1, N, 3)
        self._W, self._H_index = _hessian_maps(powers, g, nq)
        # constant pieces: the Hessian on w without the states, the rows' w columns
        P = tr.pat_P
        vals = P.values.copy()
        vals[tr.objective.sl_Px] = 0.0
        self.P_ww = _dense(P, vals)[np.ix_(self.free, self.free)]
        self.G_w = self._const_rows(tr.pat_G, equality=False)
        self.A_w = self._const_rows(tr.pat_A, equality=True)
        self.eq_rows = np.setdiff1d(np.arange(L.m_eq), np.r_[np.arange(self.nx), (L.row_dyn[:, None] + np.arange(self.nx)).ravel()])
        self.A_w = self.A_w[self.eq_rows]
        if np.any(self.P_ww[: self.nu, self.nu :]):
            raise NotImplementedError("condensing: an objective coupling the jerks with forces or slacks")
        # the constant part of H: P_ww and, on the jerks, Σ_k Γ_kᵀ diag(Px_diag) Γ_k
        self._D = tr.objective.Px_diag
        Gd = self._fold(np.broadcast_to(np.diag(np.sqrt(self._D)), (N + 1, self.nx, self.nx)))[1:].reshape(-1, self.nu)
        H_uu = self.P_ww[self.ucols, self.ucols] + Gd.T @ Gd
        self._H_uu = 0.5 * (H_uu + H_uu.T)
        self._H_rest = (self.P_ww[self.nu :, self.nu :].copy(),) if self.nw > self.nu else ()
        # the block rows' constant part K: their forces' and slacks' columns (the bound rows of C
        # need none: they are the states' change and w's bounded entries themselves)
        self.m_eq, self.m_in = len(self.eq_rows), L.m_in
        self.eq_index = np.full(L.m_eq, -1)
        self.eq_index[self.eq_rows] = np.arange(self.m_eq)
        self.w_bounded = np.r_[np.arange(self.nu), s_cols]
        self._K = np.vstack([self.A_w, self.G_w])  # the block rows' constant part
        # no block has jerk columns in A or G: the rows' jerk columns are their folded state Jacobians
        if self._K[:, self.ucols].any():
            raise NotImplementedError("condensing: a constraint block with jerk columns")
        if not np.all(np.isfinite(self._K)):
            raise NotImplementedError("condensing: a constant constraint coefficient is not finite")
        self._K_w = np.ascontiguousarray(self._K[:, self.nu :])
        m_b = self.m_eq + self.m_in
        m = m_b + N * self.nx + len(self.w_bounded)
        self._eq_mask = np.zeros(m, bool)
        self._eq_mask[: self.m_eq] = True
        self._node = np.zeros(m_b, int)  # each block row's node
        partner = np.full(m, -1)
        for blk, (nodes, rows) in zip(tr.blocks, tr.placed):
            at = np.repeat(nodes, blk.rows)
            if blk.kind == "equality":
                self._node[self.eq_index[rows]] = at
                continue
            self._node[self.m_eq + rows] = at
            if blk.kind == "band":
                self._node[self.m_eq + rows + blk.rows] = at
                r = self.m_eq + rows
                partner[r], partner[r + blk.rows] = r + blk.rows, r
        self.partner = partner if (partner >= 0).any() else None  # None: no band to pair

    def _const_rows(self, pattern, equality: bool) -> np.ndarray:
        """A pattern's matrix (A's if ``equality``, else G's) with the blocks' state-column
        values zeroed, dense on w's columns."""
        vals = pattern.values.copy()
        for blk, s in zip(self.tr.blocks, self.tr.state_slices):
            if s is not None and (blk.kind == "equality") == equality:
                vals[s] = 0.0
        M = _dense(pattern, vals)
        return M[:, self.free] if M.shape[0] else np.zeros((0, self.nw))

    def offset(self, x_hat: np.ndarray, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """d_k (N+1, nx): the states the initial-state rows ``b_0 = x̂ − X_0`` and the dynamics
        rows ``b_j = A X_{j-1} + B U_{j-1} − X_j`` give with w = 0, ``d_k = A^k b_0 + Σ_{1≤j≤k}
        A^{k-j} b_j``. The sum telescopes to ``A^k x̂ + Σ_{j<k} A^{k-1-j} B U_j − X_k``: the
        model's rollout from x̂ (3 nq,) under the jerks U (N, nq) less the states X (N+1, 3 nq),
        one product with a constant matrix (the dynamics act alike on every joint)."""
        N, nq = self.L.N, self.nq
        return (self._rollout @ np.concatenate([x_hat.reshape(3, nq), U])).reshape(N + 1, self.nx) - X

    def assemble(self, p, x_hat) -> tuple[CondensedQP, float]:
        """The condensed QP at a linearisation point, and the constant its objective omits
        (``½ zᵀPz + cᵀz = ½ wᵀHw + fᵀw + const``), from the same block rows and step bounds
        as :meth:`~.problem.Transcription.assemble`."""
        tr, L, nq = self.tr, self.L, self.nq
        c, F = tr.objective.factored(p)  # each node's state Hessian: diag(D) + F_kᵀ F_k
        d = self.offset(x_hat, p.X, p.U)
        # objective: f = c_w + Γᵀ v, v = Px d + c_x; const = ½ dᵀ Px d + c_xᵀ d = ½ dᵀ (v + c_x)
        cx = c[L.ix]
        Fd = (F @ d[..., None])[..., 0]
        v = self._D * d + (Fd[:, None, :] @ F)[:, 0] + cx
        f = c[self.free]
        f[self.ucols] += (self.Gk.reshape(-1, L.N).T @ v.reshape(-1, nq)).ravel()  # Σ_k Γ_kᵀ v_k
        const = 0.5 * float(np.vdot(d, v + cx))
        H_blocks = self.hessian(F)
        # rows: each block row's state Jacobian at its node, and its constant side
        J_all = np.zeros((self.m_eq + self.m_in, self.nx))
        le, li = np.zeros(self.m_eq), np.zeros(self.m_in)
        for _, blk, nodes, rows, g, J, s in tr.block_rows(p):
            Jr = None if J is None else J.reshape(-1, J.shape[2])
            if blk.kind == "equality":
                r = self.eq_index[rows]
                le[r] = -g.ravel()
                if Jr is not None:
                    J_all[r, : Jr.shape[1]] = Jr
                continue
            r = self.m_eq + rows
            li[rows] = -(g + s).ravel()
            if Jr is not None:
                J_all[r, : Jr.shape[1]] = Jr
            if blk.kind == "band":
                li[rows + blk.rows] = -(-g + s).ravel()
                if Jr is not None:
                    J_all[r + blk.rows, : Jr.shape[1]] = -Jr
        Jd = np.einsum("rc,rc->r", J_all, np.take(d, self._node, axis=0))  # the block rows at the states d
        # bounds: states of nodes 1…N (C w = dX there), then jerks and slacks
        lb, ub = tr.step_bounds(p)
        d_x = d[1:].ravel()
        lo = np.concatenate([le - Jd[: self.m_eq], li - Jd[self.m_eq :], lb[L.ix[1:]].ravel() - d_x, lb[L.iu].ravel(),
                             lb[L.is_].ravel()])
        hi = np.concatenate([lo[: self.m_eq], np.full(self.m_in, np.inf), ub[L.ix[1:]].ravel() - d_x, ub[L.iu].ravel(),
                             ub[L.is_].ravel()])
        z_d = np.zeros(L.nz)
        z_d[L.ix] = d
        C = CondensedRows(self._K, self._K_w, J_all, self._node, self.Gk, self.w_bounded)
        return CondensedQP(H_blocks, f, C, lo, hi, self._eq_mask, z_d, self.partner, lb, ub), const

    def expand(self, w: np.ndarray, d: np.ndarray) -> np.ndarray:
        """The full step z (nz,) of w (nw,): w on its entries, Γ w + d on the states."""
        z = d.copy()
        z[self.free] = w
        z[self.L.ix] += state_change(self.Gk, w[self.ucols], self.nq)
        return z

    def _fold(self, F: np.ndarray) -> np.ndarray:
        """Rows with state coefficients F (N+1, r, nx) at every node, as coefficients on the
        jerks (N+1, r, N nq): ``F_k Γ_k``, Γ_k = Gk[k] ⊗ I."""
        n, r = F.shape[:2]
        # (k, 1, N, 3) @ (k, r, 3, nq): a batched product, several times faster than einsum here
        return np.matmul(self._GkT, F.reshape(n, r, 3, self.nq)).reshape(n, r, self.nu)

    def hessian(self, F: np.ndarray) -> tuple[np.ndarray, ...]:
        """H's diagonal blocks for the state Hessians ``diag(D) + F_kᵀ F_k`` (F (N+1, r, nx)):
        the jerks' — the constant part plus ``Σ_k Γ_kᵀ Q_k Γ_k``, Q_k = F_kᵀ F_k over nodes 1…N
        (node 0's state is fixed: Γ_0 = 0) — and the constant block of the forces and slacks (if any).

        The jerks' block (j, l), j ≤ l, is ``Σ_{k>l} (A^{k-1-j} B)ᵀ Q_k A^{k-1-l} B = (A^{l-j} B)ᵀ
        R_l`` with ``R_l = Σ_{k>l} (A^{k-1-l})ᵀ Q_k A^{k-1-l} B``: every R_l in one product of a
        constant map with the Q_k, then every block from the N vectors g_m = A3^m b3, so the cost
        grows as N² rather than the N³ of multiplying the folded rows out (0.19 -> 0.15 ms for the
        robust dice, N = 20, nq = 9). Blocks (l, j) are the transposes, so H is exactly symmetric."""
        N, nq = self.L.N, self.nq
        F1 = F[1:]
        Q = np.matmul(F1.transpose(0, 2, 1), F1).reshape(N, 3, nq, 3, nq)  # (k, c, p, d, q)
        R = self._W @ Q.transpose(0, 1, 3, 2, 4).reshape(N * 9, nq * nq)  # (a l, p q)
        T = self._g @ R.reshape(3, N * nq * nq)  # (m, l p q)
        H_uu = np.take(T, self._H_index)  # (take: a third faster than indexing on this many)
        H_uu += self._H_uu
        return (H_uu,) + self._H_rest


def _hessian_maps(powers: list, g: np.ndarray, nq: int) -> tuple[np.ndarray, np.ndarray]:
    """The constants of :meth:`Condenser.hessian` for N = len(g) intervals: W (3 N, 9 N), with
    ``W[(a, l), (k-1, c, d)] = (A3^m)[c, a] g_m[d]``, m = k-1-l ≥ 0 (else 0; a outermost, so the
    R_l[a] come out in the order the product with the g_m takes), so that
    ``R_l[a] = Σ_{k,c,d} W Q_k[c, ·, d, ·]``; and the index (N nq, N nq) of each entry of the
    jerks' block in T (m = l-j, l, p, q) — the transposed entry below the diagonal, and on the
    diagonal blocks too, so that H is symmetric to the bit."""
    N = len(g)
    W = np.zeros((N, 3, N, 3, 3))
    for l in range(N):
        for k in range(l + 1, N + 1):
            m = k - 1 - l
            W[l, :, k - 1] = np.einsum("ca,d->acd", powers[m], g[m])
    j, p, l, q = np.meshgrid(np.arange(N), np.arange(nq), np.arange(N), np.arange(nq), indexing="ij")
    upper = (j < l) | ((j == l) & (p <= q))
    index = np.where(upper, ((l - j) * N + l) * nq * nq + p * nq + q, ((j - l) * N + j) * nq * nq + q * nq + p)
    return W.transpose(1, 0, 2, 3, 4).reshape(3 * N, 9 * N), index.reshape(N * nq, N * nq)


def _dense(pattern, values) -> np.ndarray:
    """A pattern's matrix, dense, with other values (in the pattern's registration order)."""
    return sparse.csc_matrix((values[pattern.order], pattern.indices, pattern.indptr), shape=pattern.shape).toarray()


@dataclass(frozen=True)
class CondensedStep:
    """A condensed QP as the controller sees it: the objective of a full step z and the
    safety check of a solution, by the rules of :func:`~.controller.unsafe_solution`: the bounds
    of z (the robot's limits) to ``rtol (1 + |bound|)``, the rows to ``rtol (1 + |bound| + max|w|)``."""

    q: CondensedQP
    const: float
    free: np.ndarray
    rows: int  # the rows of C that are constraint rows (the rest bound entries of z)
    # (w, C w, tol): a solution the solver already checked against every row to tol (1 + |bound|)
    known: tuple[np.ndarray, np.ndarray, float] | None = None

    def objective(self, z: np.ndarray) -> float:
        w = z[self.free]
        return float(0.5 * w @ self.q.hessian_times(w) + self.q.f @ w + self.const)

    def unsafe(self, z: np.ndarray, tolerance: float) -> str:
        if not np.all(np.isfinite(z)):
            return "rejected: solution not finite"
        rtol = max(1e-6, 10 * tolerance)
        worst = bound_violation(self.q.lb, self.q.ub, z, rtol)
        if worst > 0:
            return f"rejected: solution breaks a bound (a robot limit) by {worst:.3g}"
        w = z[self.free]
        m = self.rows
        known = self.known is not None and np.array_equal(self.known[0], w)
        if known and self.known[2] <= rtol:  # met to tol (1 + |bound|): within rtol (1 + |bound| + max|w|) too
            return ""
        Cw = (self.known[1] if known else self.q.C.dot(w))[:m]
        wmax = float(np.abs(w).max(initial=0.0))
        lo, hi = self.q.lo[:m], self.q.hi[:m]
        with np.errstate(invalid="ignore"):
            over = np.maximum(lo - Cw - rtol * (1 + np.abs(lo) + wmax),
                              np.where(np.isfinite(hi), Cw - hi - rtol * (1 + np.abs(hi) + wmax), -1.0))
        worst = float(np.concatenate([over, [-1.0]]).max())
        if not np.isfinite(worst) or worst > 0:
            return f"rejected: solution breaks a constraint row by {worst:.3g}"
        return ""

    def non_finite(self) -> str:
        """Which part holds NaN or ±inf where only finite numbers make sense ("" if none; the
        constant part of C was checked when the condenser was built)."""
        q = self.q
        parts = (("H", q.H_blocks[0]), ("f", q.f), ("C", q.C.J), ("d", q.d), ("lo", q.lo[: self.rows]))
        # one sum per part first: it is NaN or ±inf when an entry is (or, harmlessly, when
        # finite entries overflow), and costs a fraction of an elementwise test
        if np.isfinite(sum(float(a.sum()) for _, a in parts)) and not (np.isnan(q.lo).any() or np.isnan(q.hi).any()):
            return ""
        for name, a in parts:
            if not np.all(np.isfinite(a)):
                return name
        if np.isnan(q.lo).any() or np.isnan(q.hi).any():
            return "lo/hi"
        return ""
