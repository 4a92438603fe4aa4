"""What a run measured: :class:`SimSummary`, the ``--json`` output and the log's
``/run/summary`` (docs/design.md §One control step and the metrics).

Compute time is the wall time of the whole policy update call, summarised as mean, p95, max
and min in [ms] over the updates of the first :data:`COMPUTE_WINDOW_S` (``compute_ms``) and
over every update (``compute_ms_all``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

#: Compute time is summarised over the updates of the first 6 s, as in the paper's Fig. 5
#: (runs last 10 s; later updates hold a robot that has arrived) [s].
COMPUTE_WINDOW_S = 6.0


def _compute_stats(walls) -> dict[str, float]:
    """mean, p95, max, min of update wall times given in [s], in [ms] (NaN when there are none)."""
    ms = np.array(walls) * 1e3 if len(walls) else np.array([math.nan])
    return {"mean": float(ms.mean()), "p95": float(np.percentile(ms, 95)), "max": float(ms.max()), "min": float(ms.min())}


def compute_summaries(updates) -> tuple[dict[str, float], dict[str, float]]:
    """(compute_ms, compute_ms_all) of ``updates``, (update time [s], wall time [s]) pairs: the
    stats of those before :data:`COMPUTE_WINDOW_S`, and of all."""
    return (_compute_stats([w for tu, w in updates if tu < COMPUTE_WINDOW_S]),
            _compute_stats([w for _, w in updates]))


@dataclass
class SimSummary:
    """What a run measured; ``as_dict`` is the ``--json`` output."""

    log: str
    max_error_m: dict[str, float]
    dropped: list[str]
    goal_distance_m: float
    compute_ms: dict[str, float]  # updates in the first COMPUTE_WINDOW_S of the run (the paper's Fig. 5)
    sim_s: float
    wall_s: float
    updates: int = 0
    failed_updates: int = 0
    interrupted: bool = False
    warnings: list[str] = field(default_factory=list)
    scenario: dict | None = None  # clearances and projectile metrics (see ScenarioTracker)
    compute_ms_all: dict[str, float] | None = None  # every update of the run
    disturbances: dict | None = None  # settings, the drawn true bodies, the measured vibration
    fallback_updates: int = 0  # solver daqp: updates piqp solved instead (see /mpc/stats)
    commands_limited_s: float = 0.0  # time a command guard held a command at the robot's limits [s]
    braking_s: float = 0.0  # time the commands braked because the plan in force had run out [s]

    def as_dict(self) -> dict:
        return asdict(self)
