"""Whole-body MPC with balancing constraints, solved by real-time SQP (docs/design.md §Model predictive controller, paper §II-D).

Decision variables, ordered stage by stage (what piqp's multistage KKT solver needs):
``z = [x_0, u_0, xi_0, s_0,  x_1, u_1, xi_1, s_1,  …,  x_N, xi_N, s_N]`` with state
``x = [q, v, a]`` (3 nq), jerk ``u`` (nq), contact forces ``xi`` (per the balancing mode) and up to
two slacks ``s ≥ 0`` per node: one softens that node's balancing inequalities, the other its
collision distances (kept apart so an unavoidable collision never relaxes balancing).

Problem (times t_k = t + k dt, k = 0…N):

    min  Σ_k dt/2 (‖r_d - r_e(q_k)‖²_Wr + ‖x_k‖²_Wx + ‖u_k‖²_Wu + ‖xi_k‖²_Wf)
         + Σ_k (rho_1 s_k + rho_2 s_k²/2) + w_0/2 ‖h_0(x̂, xi_0)‖²
    s.t. x_0 = x̂,  x_{k+1} = A x_k + B u_k          (exact triple integrator)
         h(x_k, xi_k) = 0                 k ≥ 1    (balancing equalities, per mode)
         g(x_k, xi_k) + s_k ≥ 0,  s_k ≥ 0          (friction pyramids, collision distances)
         x_min ≤ x_k ≤ x_max (k ≥ 1),  |u_k| ≤ u_max

Choices worth knowing:
- Node 0's state is the measurement and cannot be changed, so its balancing equalities are a
  penalty (weight ``slack.initial_balance``) on the forces alone instead of hard rows that a
  noisy measurement would make infeasible.
- The slack penalty has a linear term (an exact penalty): the slack is exactly zero whenever
  the inequalities can be met; the quadratic term alone (the authors' choice) would let every
  active constraint be violated a little.
- Each policy update linearises at the previous solution shifted by the elapsed time and takes
  one SQP step (a real-time iteration), halved until the L1 merit does not increase once the goal
  has been farther than the tracking cost's knee (``line_search``); :meth:`MPC.plan` iterates to convergence.
- EE tracking uses the Gauss–Newton Hessian ``dt J_rᵀ J_r``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ..arrangement import Arrangement
from ..balancing import KinematicState
from .config import ControllerConfig
from .model import integrate, split_state
from .problem import Transcription
from .qp import QP, bound_violation
from .solvers import make_backend, resolve


def unsafe_solution(qp: QP, z: np.ndarray, tolerance: float) -> str:
    """Why a solver's "solved" ``z`` (n,) of ``qp`` must not become the plan ("" if it may).

    A solution must be finite, within every bound to ``rtol (1 + |bound|)`` and meet every row
    to ``rtol (1 + |rhs| + max|z|)``, with ``rtol = max(1e-6, 10 tolerance)`` (the solvers
    reach about 1e-12 here). The bounds are the robot's joint, velocity, acceleration and jerk
    limits, checked first, so a "solved" but absurd QP (say from an obstacle at 1e300 m) can
    never command the robot past them.
    """
    if not np.all(np.isfinite(z)):
        return "rejected: solution not finite"
    rtol = max(1e-6, 10 * tolerance)
    worst = bound_violation(qp.lb, qp.ub, z, rtol)
    if worst > 0:
        return f"rejected: solution breaks a bound (a robot limit) by {worst:.3g}"
    zmax = float(np.abs(z).max(initial=0.0))
    eq = np.abs(qp.A @ z - qp.b) - rtol * (1 + np.abs(qp.b) + zmax)
    ineq = (qp.h - qp.G @ z) - rtol * (1 + np.abs(qp.h) + zmax)
    worst = float(np.concatenate([eq, ineq, [-1.0]]).max())  # NaN propagates (Python's max would drop it)
    if not math.isfinite(worst) or worst > 0:
        return f"rejected: solution breaks a constraint row by {worst:.3g}"
    return ""


@dataclass(frozen=True)
class UpdateResult:
    """What one policy update did.

    status: solver status ("solved", or why not); success: a new plan is in force
    cost: objective of the new plan as predicted by the QP model (the kept plan's on failure)
    slack_max: largest slack after the step; violation_max: largest constraint violation of
        the linearisation point (dynamics, balancing, pyramids, collisions, bounds)
    t_linearise, t_assemble, t_solve, t_line_search: wall time of each stage [s] (the line
    search: the merit evaluations that choose the step's length)
    """

    success: bool
    status: str
    qp_iterations: int
    cost: float
    slack_max: float
    violation_max: float
    step_norm: float  # largest entry of the step in states and jerks (forces are weakly determined)
    t_linearise: float
    t_assemble: float
    t_solve: float
    resolves: int = 0  # daqp: solves after the first, rows added that the first broke
    fallback: bool = False  # daqp failed and the sparse QP was solved by piqp
    t_line_search: float = 0.0

    @property
    def t_total(self) -> float:
        return self.t_linearise + self.t_assemble + self.t_solve + self.t_line_search


@dataclass(frozen=True)
class Plan:
    """A solved trajectory starting at time t0 [s]: states X (N+1, 3 nq), jerks U (N, nq),
    forces XI (N+1, n_xi), slacks S (N+1, n_s), node spacing dt [s]."""

    t0: float
    dt: float
    X: np.ndarray
    U: np.ndarray
    XI: np.ndarray
    S: np.ndarray

    def state(self, t: float) -> np.ndarray:
        """Planned state [q, v, a] at time t (jerk held per interval; zero jerk past the end)."""
        N = len(self.U)
        tau = t - self.t0
        k = int(np.clip(math.floor(tau / self.dt), 0, N - 1))
        if tau >= N * self.dt:
            return integrate(self.X[N], np.zeros_like(self.U[0]), tau - N * self.dt)
        return integrate(self.X[k], self.U[k], tau - k * self.dt)

    def covers(self, t):
        """Whether time t [s] (a float, or an array of times: then elementwise) is inside the
        plan's horizon (past it the plan has no jerk to give)."""
        return t - self.t0 < len(self.U) * self.dt

    def jerk(self, t: float) -> np.ndarray:
        """The jerk (nq,) planned at time t [s] (held per interval; zero past the end), without
        the state :meth:`command` integrates as well."""
        N = len(self.U)
        tau = t - self.t0
        if tau >= N * self.dt:
            return np.zeros_like(self.U[0])
        return self.U[min(max(math.floor(tau / self.dt), 0), N - 1)]

    def command(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(jerk, acceleration, velocity) commands at time t, each shape (nq,)."""
        _, v, a = split_state(self.state(t))
        return self.jerk(t), a, v


def _from_problem(name: str) -> property:
    """A read-only attribute of the MPC that is its transcription's."""
    return property(lambda self: getattr(self.problem, name), doc=f"The transcription's ``{name}``.")


class MPC:
    """The balancing MPC: real-time SQP on the horizon's QP, a plan in force between updates,
    and planning to convergence. It holds the QP's transcription (``problem``, a
    :class:`~.problem.Transcription` built from the same arguments) and hands it the time of
    each update explicitly. solver: the QP solver's name (default the configuration's), whose
    :class:`~.solvers.base.Backend` (``backend``, from the registry :mod:`.solvers`; ``auto``
    resolved there) takes every SQP step."""

    robot, arr, cfg, r_dw_w, obstacles = (_from_problem(n) for n in ("robot", "arr", "cfg", "r_dw_w", "obstacles"))
    N, dt, nq, nf, bc, cone = (_from_problem(n) for n in ("N", "dt", "nq", "nf", "bc", "cone"))

    def __init__(self, robot, arrangement: Arrangement, config: ControllerConfig, r_dw_w, obstacles=(), mu_min=None,
                 solver: str | None = None):
        self.problem = Transcription(robot, arrangement, config, r_dw_w, obstacles, mu_min)
        self.solver_name = resolve(solver or config.solver, self.problem.forces)
        self.backend = make_backend(self.solver_name, self.problem, config.qp_tolerance)
        self.fallbacks = 0  # updates daqp could not solve (piqp solved them)
        # whether the EE has been farther from the goal than the tracking cost's knee this run: a
        # motion begun that far keeps its line search to the end (switched off on the way in, at
        # speed, the full steps toward 5 m dropped the bottle)
        self.went_far = False
        self.plan_: Plan | None = None
        self._z: np.ndarray | None = None  # current iterate (the plan in force, flattened)

    # ---- warm starts -----------------------------------------------------------------------------

    def initial_guess(self, x0: np.ndarray) -> np.ndarray:
        """Hold x0 over the horizon with zero jerk; forces that balance the objects at x0."""
        X = np.tile(x0, (self.N + 1, 1))
        U = np.zeros((self.N, self.nq))
        XI = np.zeros((self.N + 1, self.nf))
        if self.nf:
            ee = self.robot.ee_kinematics(*split_state(x0), derivatives=False)
            kin = KinematicState(ee.C_we, ee.omega_e, ee.alpha_e, ee.a_e)
            xi = self.bc.static_forces(kin)
            if xi is None:  # not balanceable here: least-squares forces are the best start
                xi = np.linalg.lstsq(self.bc.F, self.bc.gravito_inertial(kin)[0], rcond=None)[0][None]
            XI[:] = xi[0] if self.problem.forces else self.problem.cone_facets.Z_xi @ xi[0]  # forces' loop wrenches
        return self.problem.pack(X, U, XI, np.zeros((self.N + 1, self.problem.ns)))

    def shifted(self, plan: Plan, t: float) -> np.ndarray:
        """Warm start at time t: the plan sampled at t + k dt (jerk held; forces interpolated)."""
        N, dt = self.N, self.dt
        tau = t - plan.t0 + np.arange(N + 1) * dt
        j = np.minimum(np.maximum(np.floor(tau / dt + 1e-9).astype(int), 0), N)  # np.clip's checks cost more
        sigma = tau - j * dt
        Uext = np.vstack([plan.U, np.zeros((1, self.nq))])
        X = integrate(plan.X[j], Uext[j], sigma)
        U = Uext[j[:N]]
        jn = np.minimum(j + 1, N)
        frac = np.minimum(np.maximum(sigma / dt, 0), 1)[:, None]
        XI = plan.XI[j] + frac * (plan.XI[jn] - plan.XI[j])
        return self.problem.pack(X, U, XI, np.zeros((N + 1, self.problem.ns)))

    def unpack(self, z: np.ndarray):
        """(X, U, XI, S) of a flat z (:meth:`~.problem.Transcription.unpack`)."""
        return self.problem.unpack(z)

    def cost(self, z: np.ndarray) -> float:
        """The objective at z (:meth:`~.problem.Transcription.cost`)."""
        return self.problem.cost(z)

    def evaluate(self, plan: Plan, x_hat=None):
        """The plan's constraint residuals (:meth:`~.problem.Transcription.evaluate`)."""
        return self.problem.evaluate(plan, x_hat)

    # ---- SQP -----------------------------------------------------------------------------------------

    @property
    def condenser(self):
        """The backend's :class:`~.condensing.Condenser` (None unless it solves the condensed QP)."""
        return self.backend.condenser

    def _sqp_step(self, z: np.ndarray, x_hat: np.ndarray, t: float):
        """The QP step from z for the update at time t [s] by the backend: (point, problem
        solved, solution, (linearise, assemble, solve) wall times [s])."""
        t0 = time.perf_counter()
        p = self.problem.point(z, t)
        t1 = time.perf_counter()
        step = self.backend.step(p, x_hat)
        return p, step.problem, step.solution, (t1 - t0, step.t_assemble, step.t_solve)

    def warm_up(self, x0: np.ndarray, t: float = 0.0) -> None:
        """Pay the one-off costs — the solver's set-up and sparsity analysis, piqp's choice of KKT
        solver — on the QP at x0 and time t [s], before the clock starts. The plan is left untouched."""
        x0 = np.asarray(x0, float)
        self.backend.warm_up(self.problem.point(self.initial_guess(x0), t), x0)

    def update(self, t: float, x_hat: np.ndarray, line_search: bool | str | None = None) -> UpdateResult:
        """One real-time SQP iteration from the measured state x̂ = [q, v, a] (3 nq,) at time t [s].

        With ``line_search`` (None: the configuration's) the step is halved until the L1 merit
        (:meth:`merit`) does not increase, else the full step is taken; "far": from the first
        update whose EE (node 0's) is farther from the goal than the tracking cost's knee on. Never raises on a solver
        failure: the result says what happened and the previous plan stays in force.
        """
        if line_search is None:
            line_search = self.cfg.line_search
        x_hat = np.asarray(x_hat, float)
        z = self.shifted(self.plan_, t) if self.plan_ is not None else self.initial_guess(x_hat)
        try:
            p, qp, sol, (tl, ta, ts) = self._sqp_step(z, x_hat, t)
            violation = self.problem.violation(p, x_hat)
        except Exception as exc:  # numerical trouble anywhere must not kill a running robot
            return UpdateResult(False, f"error: {type(exc).__name__}: {exc}", 0, math.nan, math.nan, math.nan,
                                0.0, 0.0, 0.0, 0.0)
        self.fallbacks += sol.fallback
        problem = "" if sol.success else sol.status
        if sol.success:
            problem = unsafe_solution(qp, sol.x, self.cfg.qp_tolerance) if isinstance(qp, QP) else \
                qp.unsafe(sol.x, self.cfg.qp_tolerance)
        if problem:
            kept = self.cost(self._z) if self._z is not None else math.nan
            return UpdateResult(False, problem, sol.iterations, kept, math.nan, violation, 0.0, tl, ta, ts,
                                sol.resolves, sol.fallback)
        step = sol.x
        t_search = 0.0
        if line_search == "far":  # the knee of the tracking cost marks a far goal; once met, for good
            knee = self.cfg.tracking_saturation
            self.went_far = self.went_far or (
                knee is not None and float(np.linalg.norm(p.ee.r_ew_w[0] - self.problem.reference.r_dw_w[0])) > knee)
            line_search = self.went_far
        if line_search:
            t_search = time.perf_counter()
            m0 = self.problem.merit(z, x_hat, t, p=p)  # the linearisation's kinematics: no second FK at z
            for _ in range(10):
                if self.problem.merit(z + step, x_hat, t) <= m0 + 1e-12 * abs(m0):
                    break
                step = 0.5 * step
            t_search = time.perf_counter() - t_search
        z_new = z + step
        self._z = z_new
        dX, dU, _, _ = self.problem.unpack(step)
        step_max = max(np.abs(dX).max(), np.abs(dU).max())
        X, U, XI, S = self.problem.unpack(z_new)
        self.plan_ = Plan(t, self.dt, X, U, XI, S)
        return UpdateResult(True, sol.status, sol.iterations, qp.objective(step) + self.problem.cost(z, p),
                            float(S.max(initial=0.0)), violation, float(step_max), tl, ta, ts, sol.resolves, sol.fallback,
                            t_search)

    def set_goal(self, r_dw_w) -> None:
        """A new EE goal (3,) [m, world] for the updates from now on: the constant reference
        (the objective shares its arrays, so they are changed in place)."""
        r = np.asarray(r_dw_w, float)
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise ValueError(f"goal: expected 3 finite numbers (got {r!r})")
        self.problem.reference.set(r)

    def set_reference(self, r_dw_w, q_d=None, v_d=None, a_d=None, u_d=None) -> None:
        """The per-node reference for the next update (:meth:`~.reference.Reference.set`):
        r_dw_w (N+1, 3) [m], q_d, v_d, a_d and u_d (N+1, nq) or None (zero), node k at the
        update's time plus k dt. Raises ValueError on a wrong shape or a non-finite entry."""
        self.problem.reference.set(r_dw_w, q_d, v_d, a_d, u_d)

    def adopt(self, plan: Plan) -> None:
        """Put ``plan`` in force as if an update had made it (the next update warm-starts from it)."""
        self.plan_, self._z = plan, self.problem.pack(plan.X, plan.U, plan.XI, plan.S)

    def plan(self, x0: np.ndarray, max_iterations: int = 50, tol: float = 1e-4) -> tuple[Plan | None, list[UpdateResult]]:
        """SQP with a merit line search to convergence from x0 at t = 0.

        Converged when the largest step entry in states and jerks is below ``tol`` or the cost
        changes by less than 1e-9 of itself. Returns the plan and the result of every
        iteration (with the cost at each new iterate)."""
        self.plan_, self._z = None, None
        results = []
        for _ in range(max_iterations):
            r = self.update(0.0, x0, line_search=True)
            if r.success:
                r = dataclasses.replace(r, cost=self.cost(self._z))
            results.append(r)
            if not r.success:
                break
            if r.step_norm < tol or (len(results) > 1 and abs(results[-2].cost - r.cost) <= 1e-9 * abs(r.cost)):
                break
        return self.plan_, results

    def converged(self, results: list[UpdateResult], tol: float = 1e-4) -> bool:
        """Whether a :meth:`plan` run ended by its convergence test."""
        r = results[-1]
        return r.success and (r.step_norm < tol or (len(results) > 1 and abs(results[-2].cost - r.cost) <= 1e-9 * abs(r.cost)))
