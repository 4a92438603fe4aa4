"""Clarabel, an interior-point solver, through qpsolvers (docs/design.md §Solver backends)."""

from .qpsolvers_common import backends

SETTINGS = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
BACKENDS = backends("clarabel", SETTINGS)
