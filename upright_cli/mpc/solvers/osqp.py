"""OSQP, an ADMM solver, through qpsolvers (docs/design.md §Solver backends): polished, so that
it reaches the interior-point solvers' optimum."""

from .qpsolvers_common import backends

SETTINGS = dict(eps_abs=1e-7, eps_rel=1e-7, max_iter=20_000, polish=True, polish_refine_iter=10, verbose=False)
BACKENDS = backends("osqp", SETTINGS)
