"""Quadratic programs and what a solver says of one.

A :class:`QP` is ``min ½ zᵀ P z + cᵀ z  s.t.  A z = b,  G z ≥ h,  lb ≤ z ≤ ub`` with sparse
P, A, G. It is built by the transcription and solved by a backend of :mod:`.solvers`, so each
can be tested on its own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse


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


def bound_violation(lb: np.ndarray, ub: np.ndarray, z: np.ndarray, rtol: float) -> float:
    """How far z (n,) is outside ``lb ≤ z ≤ ub`` beyond ``rtol (1 + |bound|)`` at worst (≤ 0:
    within; infinite bounds are open)."""
    # an open side's term is −inf, and NaN for a NaN bound or one infinite the wrong way (what the
    # masks of finite bounds left out): the NaN-skipping maxima pass over both, so no mask is built
    with np.errstate(invalid="ignore"):
        over = np.fmax((lb - z) - rtol * (1 + np.abs(lb)), (z - ub) - rtol * (1 + np.abs(ub)))
    return float(np.fmax.reduce(over, initial=-1.0))
