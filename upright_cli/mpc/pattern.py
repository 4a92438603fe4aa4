"""Sparse matrices with a fixed sparsity pattern, refilled in place every SQP iteration.

Building a scipy matrix from blocks costs milliseconds; gathering a flat value vector into
the CSC data array of a pattern fixed at set-up costs microseconds. Blocks are registered
once (position, structural mask); each update writes every block's values into one flat
vector, in registration order, and ``fill`` permutes it into CSC order in a single gather.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import sparse


@dataclass
class PatternBuilder:
    """Collects blocks of a (rows, cols) matrix. Blocks must not overlap."""

    shape: tuple[int, int]
    _rows: list = field(default_factory=list)
    _cols: list = field(default_factory=list)
    _vals: list = field(default_factory=list)
    _size: int = 0

    def add(self, r0, c0, mask: np.ndarray, value: np.ndarray | None = None) -> slice:
        """Register one block per offset pair (r0, c0 may be arrays of the same length).

        mask: structural nonzeros of the block, shape (h, w) bool
        value: constant values (broadcast to (len(r0), h, w)); None for values set per update
        Returns the slice of the flat value vector holding the blocks, block-major then
        row-major over the mask's nonzeros.
        """
        r0, c0 = np.atleast_1d(r0), np.atleast_1d(c0)
        mask = np.asarray(mask, bool)
        ii, jj = np.nonzero(mask)
        rows = (r0[:, None] + ii[None]).ravel()
        cols = (c0[:, None] + jj[None]).ravel()
        if value is None:
            vals = np.zeros(len(rows))
        else:
            vals = np.broadcast_to(np.asarray(value, float), (len(r0),) + mask.shape)[:, ii, jj].ravel()
        self._rows.append(rows)
        self._cols.append(cols)
        self._vals.append(vals)
        s = slice(self._size, self._size + len(rows))
        self._size += len(rows)
        return s

    def build(self) -> "Pattern":
        rows = np.concatenate(self._rows) if self._rows else np.zeros(0, int)
        cols = np.concatenate(self._cols) if self._cols else np.zeros(0, int)
        vals = np.concatenate(self._vals) if self._vals else np.zeros(0)
        order = np.lexsort((rows, cols))
        key = cols[order] * self.shape[0] + rows[order]
        if len(key) and np.any(np.diff(key) == 0):
            raise ValueError("overlapping blocks in sparsity pattern")
        indptr = np.searchsorted(cols[order], np.arange(self.shape[1] + 1))
        return Pattern(self.shape, rows[order].astype(np.int32), indptr.astype(np.int32), order, vals)


@dataclass
class Pattern:
    """A CSC sparsity pattern and the flat value vector it gathers from.

    values: flat block values in registration order (constant blocks pre-filled); write the
        per-update blocks into their slices, then call :meth:`matrix`.
    """

    shape: tuple[int, int]
    indices: np.ndarray
    indptr: np.ndarray
    order: np.ndarray
    values: np.ndarray

    @property
    def nnz(self) -> int:
        return len(self.order)

    def matrix(self) -> sparse.csc_matrix:
        """The CSC matrix of the current values (a new object sharing the fixed pattern)."""
        m = sparse.csc_matrix((self.values[self.order], self.indices, self.indptr), shape=self.shape)
        m.has_sorted_indices = True
        return m
