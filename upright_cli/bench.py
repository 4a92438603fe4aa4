"""Benchmark of the MPC policy update (``upright bench``).

Each case (arrangement × constraint mode) runs the controller in closed loop against its own
model — the state handed to update i+1 is the plan of update i evaluated 10 ms later — so the
linearisation point, and with it the QP's active set, moves as it does in a simulation. One
untimed solve first pays the one-off costs (sparsity analysis, KKT-solver choice), as a
controller would before the robot starts moving (:meth:`MPC.warm_up`). Reported per stage: median, p95 and max [ms].

``scenario``: the rollout starts at the scenario's start and the controllers avoid its
obstacles; a sudden obstacle jumps at its time, and each thrown ball is known exactly (its
ballistic state, as a perfect estimator would give it) from when it rises above its
``visible_above`` height until it falls low again, so the update after a ball is first
seen — the worst case of an active-set solver — is timed too.

``compare``: a second controller with another QP solver is updated from the same states at
the same times (and, with a task, the same references), each warm-started from its own plans;
``ratio`` is this solver's median total over the other's. The two alternate in blocks of
:data:`BLOCK` updates, so both see the same machine load within a fraction of a second while
each runs as it would on a robot, alone between its own updates: alternating every update
charged the lighter controller for the other's (docs/design.md §Timing a comparison).
``compare_balancing``: the second controller's balancing formulation (``forces``: the paper's
contact-force variables; None: the case's own), so a formulation is timed against another.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .arrangement import load_arrangement, resolve_arrangement
from .mpc import MPC, load_config
from .robot import goal_from_offset, home_state, shared_robot

BLOCK = 20  # updates per block of a comparison
STAGES = ("total", "linearise", "assemble", "solve", "line_search")


@dataclass(frozen=True)
class BenchResult:
    """Times of every timed update of one case, shape (updates, 5) [ms] in :data:`STAGES` order."""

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
    balancing: str = ""  # the formulation: cone (forces eliminated), forces, or none (a mode without forces)
    costs: np.ndarray | None = None  # per update: the QP model's cost of the new plan (UpdateResult.cost)
    contact_points: int = 0  # the arrangement's (what the QP grows with)

    def stats(self) -> dict:
        out = {}
        for i, name in enumerate(STAGES):
            t = self.times_ms[:, i]
            out[f"{name}_ms"] = {"median": float(np.median(t)), "p95": float(np.percentile(t, 95)), "max": float(t.max())}
        return out

    def as_dict(self) -> dict:
        res = self.resolves if self.resolves is not None else np.zeros(len(self.times_ms), int)
        out = {"robot": self.robot, "arrangement": self.arrangement, "constraints": self.constraints, "solver": self.solver,
               "balancing": self.balancing, "contact_points": self.contact_points,
               "updates": int(len(self.times_ms)), **self.stats(), "failures": self.failures,
               "qp_iterations_median": self.qp_iterations_median,
               "resolves": {"total": int(res.sum()), "max": int(res.max(initial=0))}, "fallbacks": self.fallbacks}
        if self.compare is not None:
            other = self.compare.stats()["total_ms"]
            out["compare"] = {"solver": self.compare.solver, "balancing": self.compare.balancing, "total_ms": other,
                              "ratio": self.stats()["total_ms"]["median"] / other["median"],
                              "failures": self.compare.failures}
        return out


def bench_case(arrangement: str, mode: str, solver: str | None = None, updates: int = 200,
               goal=(2.0, 0.0, -0.25), control_period: float = 0.01, config_path=None, on_update=None,
               robot=None, compare: str | None = None, scenario=None, seed: int = 0, task=None,
               compare_balancing: str | None = None) -> BenchResult:
    """Time ``updates`` policy updates of one case (see the module docstring); robot: a robot
    file or shipped robot's name (None: the default); compare: a second QP solver timed on the
    same updates; scenario: a scenario file whose obstacles and balls are avoided (seed: of
    the balls' launch perturbations); task: a task file the rollout follows instead of the goal
    (its reference set before each update, outside the timed update; a simulation's compute time
    includes it)."""
    robot = shared_robot(robot)
    arr = load_arrangement(resolve_arrangement(arrangement))
    cfg = load_config(config_path, mode=mode, solver=solver)
    q0, throws, sc = robot.home.copy(), (), None
    if scenario is not None:
        from .scenario import load_scenario

        sc = load_scenario(scenario)
        q0 = sc.start(robot)
        throws = sc.throws(goal_from_offset(robot, (0.0, 0.0, 0.0), q0), np.random.default_rng(seed))
    run = None
    if task is not None:
        from .tasks import start_task

        run, cfg = start_task(task, robot, cfg, q0)

    def controller(name=None, balancing=None):
        obstacles = sc.controller_obstacles(cfg.projectile.constraint) if sc is not None else ()
        c = cfg if balancing is None else cfg.model_copy(update={"balancing": balancing})
        return MPC(robot, arr, c, goal_from_offset(robot, goal, q0), obstacles, solver=name)

    mpcs = [controller()] + ([controller(compare, compare_balancing)] if compare is not None else [])
    x = home_state(robot, q0)
    for mpc in mpcs:
        mpc.warm_up(x)  # one-off set-up, untimed
    mpc = mpcs[0]
    rows = [[] for _ in mpcs]
    failures, iters, resolves = [0] * len(mpcs), [[] for _ in mpcs], [[] for _ in mpcs]
    costs = [[] for _ in mpcs]

    def timed(j, m, t, x):
        r = m.update(t, x)
        rows[j].append((r.t_total, r.t_linearise, r.t_assemble, r.t_solve, r.t_line_search))
        failures[j] += not r.success
        iters[j].append(r.qp_iterations)
        resolves[j].append(r.resolves)
        costs[j].append(r.cost)

    def inputs(m, t, ref):
        _see_balls(m, throws, t)
        if ref is not None:
            m.set_reference(*ref)

    # the first controller drives the rollout for BLOCK updates; each other one then takes the
    # same times, states and references in the same order (docs/design.md §Timing a comparison)
    for start in range(0, updates, BLOCK):
        seen = []
        for i in range(start, min(start + BLOCK, updates)):
            t = i * control_period
            ref = run.reference(t) if run is not None else None
            seen.append((t, x, ref))
            inputs(mpc, t, ref)
            timed(0, mpc, t, x)
            # the model follows the first controller's plan in force; with none yet, it holds still
            x = mpc.plan_.state(t + control_period) if mpc.plan_ is not None else x
            if run is not None:
                q = x[: robot.nq]
                run.observe(t + control_period, robot.ee_pose(q)[0], q)
            if on_update:
                on_update()
        for j, m in enumerate(mpcs[1:], 1):
            for t, x_i, ref in seen:
                inputs(m, t, ref)
                timed(j, m, t, x_i)
    results = [BenchResult(arr.name, cfg.mode, m.solver_name, np.array(rows[j]) * 1e3, failures[j],
                           float(np.median(iters[j])), robot.name, np.array(resolves[j]), m.fallbacks,
                           balancing="cone" if m.cone else "forces" if m.nf else "none", costs=np.array(costs[j]),
                           contact_points=sum(len(c.points) for c in arr.contacts))
               for j, m in enumerate(mpcs)]
    return dataclasses.replace(results[0], compare=results[1]) if compare is not None else results[0]


def _see_balls(mpc, throws, t: float) -> None:
    """Each thrown ball's exact state (t, r, v) handed to the controller's projectile of that
    name once it is above its visible_above height, until it falls below FORGET_BELOW (as the
    simulator's tracker forgets it)."""
    from .obstacles import FORGET_BELOW, Projectile
    from .vocabulary import GRAVITY_W

    known = {o.name: o for o in mpc.obstacles if isinstance(o, Projectile)}
    for th in throws:
        h = t - th.spec.launch_time
        if h < 0 or th.spec.name not in known:
            continue
        r = th.r0_w + th.v0_w * h + 0.5 * GRAVITY_W * h * h
        p = known[th.spec.name]
        if r[2] < FORGET_BELOW:
            p.estimate = None
        elif p.estimate is not None or r[2] >= th.spec.visible_above:
            p.estimate = (t, r, th.v0_w + GRAVITY_W * h)
