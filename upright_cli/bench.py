"""Benchmark of the MPC policy update (``upright bench``).

Each case (arrangement × constraint mode) runs the controller in closed loop against its own
model — the state handed to update i+1 is the plan of update i evaluated 10 ms later — so the
linearisation point, and with it the QP's active set, moves as it does in a simulation. One
untimed solve first pays the one-off costs (sparsity analysis, KKT-solver choice), as a
controller would before the robot starts moving (:meth:`MPC.warm_up`). Reported per stage: median, p95 and max [ms].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arrangement import load_arrangement, resolve_arrangement
from .mpc import MPC, load_config
from .planning import goal_from_offset, home_state, shared_robot

STAGES = ("total", "linearise", "assemble", "solve")


@dataclass(frozen=True)
class BenchResult:
    """Times of every timed update of one case, shape (updates, 4) [ms] in :data:`STAGES` order."""

    arrangement: str
    constraints: str
    solver: str
    times_ms: np.ndarray
    failures: int
    qp_iterations_median: float
    robot: str = "thing"

    def stats(self) -> dict:
        out = {}
        for i, name in enumerate(STAGES):
            t = self.times_ms[:, i]
            out[f"{name}_ms"] = {"median": float(np.median(t)), "p95": float(np.percentile(t, 95)), "max": float(t.max())}
        return out

    def as_dict(self) -> dict:
        return {"robot": self.robot, "arrangement": self.arrangement, "constraints": self.constraints, "solver": self.solver,
                "updates": int(len(self.times_ms)), **self.stats(), "failures": self.failures,
                "qp_iterations_median": self.qp_iterations_median}


def bench_case(arrangement: str, mode: str, solver: str | None = None, updates: int = 200,
               goal=(2.0, 0.0, -0.25), control_period: float = 0.01, config_path=None, on_update=None,
               robot=None) -> BenchResult:
    """Time ``updates`` policy updates of one case (see the module docstring); robot: a robot
    file or shipped robot's name (None: the default)."""
    robot = shared_robot(robot)
    arr = load_arrangement(resolve_arrangement(arrangement))
    cfg = load_config(config_path, mode=mode, solver=solver)
    mpc = MPC(robot, arr, cfg, goal_from_offset(robot, goal))
    x = home_state(robot)
    mpc.warm_up(x)  # one-off set-up, untimed

    def advance(x, t):  # the model follows the plan in force; with none yet, it holds still
        return mpc.plan_.state(t) if mpc.plan_ is not None else x

    rows, failures, iters = [], 0, []
    for i in range(updates):
        t = i * control_period
        r = mpc.update(t, x)
        rows.append((r.t_total, r.t_linearise, r.t_assemble, r.t_solve))
        failures += not r.success
        iters.append(r.qp_iterations)
        x = advance(x, t + control_period)
        if on_update:
            on_update()
    return BenchResult(arr.name, cfg.mode, mpc.solver_name, np.array(rows) * 1e3, failures, float(np.median(iters)),
                       robot.name)
