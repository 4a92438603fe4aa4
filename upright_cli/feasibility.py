"""The force-feasibility QP, written once (docs/design.md §Balancing): which contact forces in
the friction pyramids come closest to a required contact wrench.

Given the contact wrench matrix F (m, n), the pyramid matrix D (n_ineq, n) (``D xi ≥ 0``) and the
wrench b (m,) each node needs (the gravito-inertial wrench of every balanced object), two
questions are asked of the same constraints:

- ``exact``: is there any xi with ``F xi = b`` and ``D xi ≥ 0``? Answered by the smallest-norm
  such xi, ``min ½‖xi‖²`` (None when there is none).
- least squares: ``min ½‖e‖² + ε ½‖xi‖²  s.t.  F xi + e = b,  D xi ≥ 0`` — the explicit
  residual e keeps the QP well conditioned where F has dependent columns, and a node that no
  admissible forces balance still gets the closest forces and how far off they are.

Both are solved by Clarabel through qpsolvers, node by node: the least-squares problem with
tight tolerances (its residual is the answer, compared with small thresholds), the exact one
with Clarabel's own (a yes/no and a warm start for the controller's forces).
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np

#: Weight ε of ½‖xi‖² in the least-squares problem: it only picks one xi among equally close ones.
FORCE_WEIGHT = 1e-9
#: Clarabel's accuracy for the least-squares problem, far below any residual of interest.
_TOLERANCES = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)


class ForceFit(NamedTuple):
    """Forces found for N nodes.

    xi: the forces, shape (N, n) [N] (NaN rows where the QP found none)
    residual: ``‖b - F xi‖`` per node, shape (N,) [N and N m mixed, as the rows of b]
        (inf where no forces were found)
    """

    xi: np.ndarray
    residual: np.ndarray

    @property
    def found(self) -> np.ndarray:
        """Whether forces were found at each node, shape (N,) bool."""
        return np.isfinite(self.residual)


def fit_forces(F: np.ndarray, D: np.ndarray, b: np.ndarray, exact: bool) -> ForceFit:
    """Forces xi with ``D xi ≥ 0`` meeting ``F xi = b`` (``exact``) or coming closest to it
    (least squares), for every row of b (N, m). See the module docstring for both problems."""
    import qpsolvers
    from scipy import sparse

    b = np.atleast_2d(np.asarray(b, float))
    F, D = np.asarray(F, float), np.asarray(D, float).reshape(-1, F.shape[1])
    n, m = F.shape[1], F.shape[0]
    xi, residual = np.full((len(b), n), np.nan), np.full(len(b), np.inf)
    if n == 0:  # no forces: the wrench itself is the residual, met only where it is zero
        residual = np.linalg.norm(b, axis=1)
        return ForceFit(np.zeros((len(b), 0)), np.where(residual == 0, 0.0, np.inf) if exact else residual)
    if exact:
        P = sparse.identity(n, format="csc")
        A = sparse.csc_matrix(F)
        G = sparse.csc_matrix(-D)
        width = n
    else:
        P = sparse.diags(np.r_[np.full(n, FORCE_WEIGHT), np.ones(m)]).tocsc()
        A = sparse.hstack([sparse.csc_matrix(F), sparse.identity(m)], format="csc")
        G = sparse.hstack([sparse.csc_matrix(-D), sparse.csc_matrix((len(D), m))], format="csc")
        width = n + m
    settings = {} if exact else _TOLERANCES
    for k in range(len(b)):
        with warnings.catch_warnings():  # infeasibility is an answer here, not a warning
            warnings.simplefilter("ignore")
            z = qpsolvers.solve_qp(P, np.zeros(width), G, np.zeros(len(D)), A, b[k], solver="clarabel", **settings)
        if z is not None:
            xi[k] = z[:n]
            residual[k] = np.linalg.norm(b[k] - F @ xi[k])
    return ForceFit(xi, residual)


__all__ = ["ForceFit", "fit_forces", "FORCE_WEIGHT"]
