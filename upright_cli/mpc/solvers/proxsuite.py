"""proxsuite's ProxQP (name ``proxqp``), sparse backend, through qpsolvers (docs/design.md §Solver backends)."""

from .qpsolvers_common import backends

SETTINGS = dict(eps_abs=1e-9, backend="sparse")
BACKENDS = backends("proxqp", SETTINGS)
