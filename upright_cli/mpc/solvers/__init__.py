"""The controller's QP backends, one module per backend, and the registry that names them
(docs/design.md §Solver backends).

Every name of :data:`~..config.SOLVERS` but ``auto`` is a key of :data:`BACKENDS`, whose value
makes the :class:`~.base.Backend` of a transcription: ``BACKENDS[name](problem, tolerance)``.
``auto`` is resolved by :func:`resolve`, the one place its rule is written.
"""

from __future__ import annotations

from ...errors import UprightError
from ..config import SOLVERS
from . import clarabel, daqp, osqp, piqp, proxsuite
from .base import Backend, QPSolver, SparseBackend, Step, non_finite_data, single_blas_thread
from .piqp import PiqpSolver
from .qpsolvers_common import QpsolversSolver

#: Each backend by name (a callable ``(problem, tolerance) -> Backend``).
BACKENDS = {**piqp.BACKENDS, **daqp.BACKENDS, **clarabel.BACKENDS, **proxsuite.BACKENDS, **osqp.BACKENDS}
#: The qpsolvers settings of the backends reached through qpsolvers.
_QPSOLVERS_SETTINGS = {"clarabel": clarabel.SETTINGS, "proxqp": proxsuite.SETTINGS, "osqp": osqp.SETTINGS}


def resolve(name: str, has_forces: bool) -> str:
    """The backend a solver name stands for: ``auto`` is daqp on the condensed QP where the
    problem has no contact-force variables (condensing pays where w is the jerks, slacks and at
    most a few loop wrenches per node), piqp on the sparse QP where it has; any other name itself."""
    if name == "auto":
        return "piqp" if has_forces else "daqp"
    if name not in BACKENDS:
        raise UprightError(f"unknown QP solver '{name}' (choose from {', '.join(SOLVERS)})")
    return name


def make_backend(name: str, problem, tolerance: float) -> Backend:
    """The backend ``name`` (after :func:`resolve`) of a transcription."""
    return BACKENDS[resolve(name, problem.forces)](problem, tolerance)


def make_solver(name: str, tolerance: float = 1e-7, stages: int = 21) -> QPSolver:
    """A sparse-QP solver alone: ``piqp`` (KKT solver chosen by stage size; ``stages``: N + 1),
    ``piqp-ldlt`` / ``piqp-multistage``, or a qpsolvers backend by its qpsolvers name (the
    settings of its module where it has one)."""
    if name in piqp.KKT:
        return piqp.solver(name, tolerance, stages)
    return QpsolversSolver(name, _QPSOLVERS_SETTINGS.get(name))


__all__ = ["BACKENDS", "Backend", "PiqpSolver", "QPSolver", "QpsolversSolver", "SparseBackend", "Step", "make_backend",
           "make_solver", "non_finite_data", "resolve", "single_blas_thread"]
