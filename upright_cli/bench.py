"""Benchmark of the MPC policy update (``upright bench``).

Each case (arrangement × constraint mode) runs the controller in closed loop against its own
model — the state handed to update i+1 is the plan of update i evaluated 10 ms later — so the
linearisation point, and with it the QP's active set, moves as it does in a simulation. One
untimed solve first pays the one-off costs (sparsity analysis, KKT-solver choice), as a
controller would before the robot starts moving (:meth:`MPC.warm_up`). Reported per stage: median, p95 and max [ms].

``compare``: a second controller with another QP solver is updated from the same states at
the same times, each warm-started from its own plans, and timed alongside (so both see the
same machine load); ``ratio`` is this solver's median total over the other's.
"""

from __future__ import annotations

import dataclasses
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
    resolves: np.ndarray | None = None  # per update (daqp's solves after its first)
    fallbacks: int = 0
    compare: "BenchResult | None" = None

    def stats(self) -> dict:
        out = {}
        for i, name in enumerate(STAGES):
            t = self.times_ms[:, i]
            out[f"{name}_ms"] = {"median": float(np.median(t)), "p95": float(np.percentile(t, 95)), "max": float(t.max())}
        return out

    def as_dict(self) -> dict:
        res = self.resolves if self.resolves is not None else np.zeros(len(self.times_ms), int)
        out = {"robot": self.robot, "arrangement": self.arrangement, "constraints": self.constraints, "solver": self.solver,
               "updates": int(len(self.times_ms)), **self.stats(), "failures": self.failures,
               "qp_iterations_median": self.qp_iterations_median,
               "resolves": {"total": int(res.sum()), "max": int(res.max(initial=0))}, "fallbacks": self.fallbacks}
        if self.compare is not None:
            other = self.compare.stats()["total_ms"]
            out["compare"] = {"solver": self.compare.solver, "total_ms": other,
                              "ratio": self.stats()["total_ms"]["median"] / other["median"],
                              "failures": self.compare.failures}
        return out


def bench_case(arrangement: str, mode: str, solver: str | None = None, updates: int = 200,
               goal=(2.0, 0.0, -0.25), control_period: float = 0.01, config_path=None, on_update=None,
               robot=None, compare: str | None = None) -> BenchResult:
    """Time ``updates`` policy updates of one case (see the module docstring); robot: a robot
    file or shipped robot's name (None: the default); compare: a second QP solver timed on the
    same updates."""
    robot = shared_robot(robot)
    arr = load_arrangement(resolve_arrangement(arrangement))
    cfg = load_config(config_path, mode=mode, solver=solver)
    mpcs = [MPC(robot, arr, cfg, goal_from_offset(robot, goal))]
    if compare is not None:
        mpcs.append(MPC(robot, arr, cfg, goal_from_offset(robot, goal), solver=compare))
    x = home_state(robot)
    for mpc in mpcs:
        mpc.warm_up(x)  # one-off set-up, untimed
    mpc = mpcs[0]
    rows = [[] for _ in mpcs]
    failures, iters, resolves = [0] * len(mpcs), [[] for _ in mpcs], [[] for _ in mpcs]
    for i in range(updates):
        t = i * control_period
        for j, m in enumerate(mpcs):  # the same state and time for each
            r = m.update(t, x)
            rows[j].append((r.t_total, r.t_linearise, r.t_assemble, r.t_solve))
            failures[j] += not r.success
            iters[j].append(r.qp_iterations)
            resolves[j].append(r.resolves)
        # the model follows the first controller's plan in force; with none yet, it holds still
        x = mpc.plan_.state(t + control_period) if mpc.plan_ is not None else x
        if on_update:
            on_update()
    results = [BenchResult(arr.name, cfg.mode, m.solver_name, np.array(rows[j]) * 1e3, failures[j],
                           float(np.median(iters[j])), robot.name, np.array(resolves[j]), m.fallbacks)
               for j, m in enumerate(mpcs)]
    return dataclasses.replace(results[0], compare=results[1]) if compare is not None else results[0]
