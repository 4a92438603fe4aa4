"""Where every decision variable and every row of the QP lives, computed once from the list of
constraint blocks (docs/design.md §Model predictive controller).

Variables, stage by stage (what piqp's multistage KKT solver needs):
``z = [x_0, u_0, xi_0, s_0,  x_1, u_1, xi_1, s_1,  …,  x_N, xi_N, s_N]``.

Equality rows: the initial state (3 nq), then per node k the equality blocks applying at k and the
dynamics k → k+1. Inequality rows: per node k, the inequality and band blocks applying at k, in
the order of the list (a band's two rows per value: ``+g`` rows, then ``−g`` rows).

Slacks per node: the balancing group (one column shared by all its blocks, or with
``grouping: row`` one per row, blocks in list order) and then the collision group (one column).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .base import Block


@dataclass(frozen=True, eq=False)
class Layout:
    """N: intervals; nq: joints; nf: forces per node; ns: slacks per node; nz: variables.

    xo, fo, so: offset of x_k, xi_k, s_k in z, shape (N+1,); uo: of u_k, shape (N,)
    ix, iu, if_, is_: every variable's index in z, shapes (N+1, 3 nq), (N, nq), (N+1, nf), (N+1, ns)
    m_eq, m_in: equality and inequality rows; row_dyn: first row of the dynamics k → k+1 (N,)
    rows: per block, its first row at each node (equality or inequality rows by its kind),
        shape (N+1,), −1 at nodes before its first
    slacks: per block, its slack columns within a node's s (None: not softened)
    n_sbal: balancing slacks per node (the collision slack, if any, follows them)
    """

    N: int
    nq: int
    nf: int
    ns: int
    nz: int
    xo: np.ndarray
    uo: np.ndarray
    fo: np.ndarray
    so: np.ndarray
    m_eq: int
    m_in: int
    row_dyn: np.ndarray
    rows: tuple[np.ndarray, ...]
    slacks: tuple[slice | None, ...]
    n_sbal: int

    @cached_property
    def ix(self) -> np.ndarray:
        return self.xo[:, None] + np.arange(3 * self.nq)

    @cached_property
    def iu(self) -> np.ndarray:
        return self.uo[:, None] + np.arange(self.nq)

    @cached_property
    def if_(self) -> np.ndarray:
        return self.fo[:, None] + np.arange(self.nf)

    @cached_property
    def is_(self) -> np.ndarray:
        return self.so[:, None] + np.arange(self.ns)

    def unpack(self, z: np.ndarray):
        """(X (N+1, 3 nq), U (N, nq), XI (N+1, nf), S (N+1, ns)), copies out of a flat z (nz,)."""
        return z[self.ix], z[self.iu], z[self.if_], z[self.is_]

    def pack(self, X, U, XI, S) -> np.ndarray:
        """The flat z (nz,) of states, jerks, forces and slacks (shapes as :meth:`unpack`)."""
        z = np.zeros(self.nz)
        z[self.ix], z[self.iu], z[self.if_], z[self.is_] = X, U, XI, S
        return z

    def nodes(self, block: Block) -> np.ndarray:
        """The nodes a block applies to."""
        return np.arange(block.first_node, self.N + 1)


def build_layout(N: int, nq: int, nf: int, blocks: list[Block], grouping: str = "node") -> Layout:
    """The layout of a horizon of N intervals for nq joints, with nf forces per node and these blocks.
    grouping: ``node`` (one balancing slack per node) or ``row`` (one per balancing row)."""
    slacks: list[slice | None] = []
    balancing = [b for b in blocks if b.slack == "balancing"]
    n_sbal = sum(b.rows for b in balancing) if grouping == "row" else int(bool(balancing))
    n_col = int(any(b.slack == "collision" for b in blocks))
    start = 0
    for b in blocks:
        if b.slack == "balancing":
            if grouping == "row":
                slacks.append(slice(start, start + b.rows))
                start += b.rows
            else:
                slacks.append(slice(0, 1))
        elif b.slack == "collision":
            slacks.append(slice(n_sbal, n_sbal + 1))
        else:
            slacks.append(None)
    ns = n_sbal + n_col
    NX, NU = 3 * nq, nq
    stage = NX + NU + nf + ns
    xo = np.arange(N + 1) * stage
    uo = xo[:N] + NX
    fo = xo + np.r_[np.full(N, NX + NU), NX]
    so = fo + nf
    nz = int(xo[N] + NX + nf + ns)
    rows = [np.full(N + 1, -1) for _ in blocks]
    row_dyn = np.zeros(N, int)
    r = NX  # the initial state's rows come first
    for k in range(N + 1):
        for i, b in enumerate(blocks):
            if b.kind == "equality" and k >= b.first_node:
                rows[i][k] = r
                r += b.rows
        if k < N:
            row_dyn[k] = r
            r += NX
    m_eq, r = r, 0
    for k in range(N + 1):
        for i, b in enumerate(blocks):
            if b.kind != "equality" and k >= b.first_node:
                rows[i][k] = r
                r += b.rows * (2 if b.kind == "band" else 1)
    return Layout(N, nq, nf, ns, nz, xo, uo, fo, so, m_eq, r, row_dyn, tuple(rows), tuple(slacks), n_sbal)
