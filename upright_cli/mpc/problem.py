"""The transcription of one horizon into a QP (docs/design.md §Model predictive controller):
the constraint blocks of a mode, configuration and scene, their layout, the sparsity patterns,
and the QP of the step at a linearisation point; also the nonlinear problem's cost, merit and
constraint violation there. :class:`~.controller.MPC` holds one and runs SQP on it; the time of
an update (obstacles are predicted from it) is an argument of :meth:`Transcription.point`, so
the transcription itself never changes after it is built.

Problem (times t_k = t + k dt, k = 0…N), objective in :mod:`.objective`:

    min  J(x, u, xi, s)
    s.t. x_0 = x̂,  x_{k+1} = A x_k + B u_k          (exact triple integrator)
         equality blocks g(x_k, xi_k) = 0           (balancing rows the forces can meet)
         inequality blocks g(x_k, xi_k) + s_k ≥ 0,  band blocks |g(x_k)| ≤ s_k,  s_k ≥ 0
         x_min ≤ x_k ≤ x_max (k ≥ 1),  |u_k| ≤ u_max
"""

from __future__ import annotations

from functools import cached_property

import math
from typing import NamedTuple

import numpy as np

from ..arrangement import Arrangement
from ..balancing import balancing_constraints
from .config import ControllerConfig
from .constraints import BalancingEquality, ForceFreeBand, FrictionPyramid, ObstacleClearance, Point, WrenchCone, build_layout
from .formulation import formulate
from .model import discrete_dynamics, split_state
from .objective import Objective
from .pattern import PatternBuilder
from .qp import QP
from .reference import Reference


class Transcription:
    """The QP pieces of the balancing MPC for one robot, arrangement, goal and configuration.

    robot: :class:`upright_cli.robot.RobotModel`
    r_dw_w: goal EE position in the world, shape (3,) [m]: the constant :class:`~.reference.Reference`
        the objective starts with (``reference``, replaced in place by a task before each update)
    obstacles: spheres the robot's collision spheres must stay clear of (anything with name,
        radius and ``nearest(t, tau, r_s, names)``, see :mod:`upright_cli.obstacles`)
    mu_min: robust-mode friction per contact (computed from the arrangement when None)
    """

    def __init__(self, robot, arrangement: Arrangement, config: ControllerConfig, r_dw_w, obstacles=(), mu_min=None):
        self.robot, self.arr, self.cfg = robot, arrangement, config
        self.obstacles = tuple(obstacles)
        self.N, self.dt = config.n_nodes, config.dt
        self.nq = robot.nq
        self.A, self.B = discrete_dynamics(self.dt, self.nq)
        self.bc = balancing_constraints(arrangement, config.mode, mu_min)
        f = formulate(self.bc, config, robot, self.obstacles)
        self.blocks, self.nf, self.cone_facets, self.T_c, self.residual = f.blocks, f.nf, f.cone, f.T_c, f.residual
        self.cone = f.cone is not None  # forces eliminated (DR1, DR6)
        self.forces = f.residual.forces  # the free variables are contact forces
        self.layout = build_layout(self.N, self.nq, self.nf, self.blocks, config.slack.grouping)
        self.nz, self.ns = self.layout.nz, self.layout.ns
        L = self.layout  # each block's nodes and first rows, fixed by the layout
        self.placed = [(L.nodes(b), (L.rows[i][L.nodes(b)][:, None] + np.arange(b.rows)).ravel())
                        for i, b in enumerate(self.blocks)]
        self.reference = Reference.constant(r_dw_w, self.N + 1, self.nq)
        self.objective = Objective(config, self.layout, self.residual, self.T_c, self.reference)
        self._tau = np.arange(self.N + 1) * self.dt
        self._build_patterns()

    @cached_property
    def real_balancing(self):
        """The objects' balancing with their real friction (``full``: mu − margin, whatever this
        problem's mode): what a plan's forces are fitted to (:func:`~.forces.plan_forces`), made
        once rather than at every fit."""
        return balancing_constraints(self.arr, "full")

    @property
    def r_dw_w(self) -> np.ndarray:
        """The EE position the horizon heads for: the reference's last node, shape (3,) [m]
        (a goal point's r_d; a view)."""
        return self.reference.r_dw_w[-1]

    # ---- blocks and layout ---------------------------------------------------------------------

    def block(self, kind: type):
        """The block of a class (None if this problem has none)."""
        return next((b for b in self.blocks if isinstance(b, kind)), None)

    def _add_slack(self, Gb, b, i, rows, nodes) -> None:
        """Slack columns of a block's rows at these nodes: the shared slack or one per row."""
        group = self.layout.slacks[i]
        width = group.stop - group.start
        mask = np.ones((b.rows, 1), bool) if width == 1 and b.rows > 1 else np.eye(b.rows, dtype=bool)
        Gb.add(rows, self.layout.so[nodes] + group.start, mask, 1.0)

    def _build_patterns(self):
        N, L = self.N, self.layout
        # --- equality constraint matrix: the initial state, the dynamics, the equality blocks
        Ab = PatternBuilder((L.m_eq, L.nz))
        NX = 3 * self.nq
        Ab.add(0, L.xo[0], np.eye(NX, dtype=bool), np.eye(NX))
        Ab.add(L.row_dyn, L.xo[:N], self.A != 0, -self.A)
        Ab.add(L.row_dyn, L.uo, self.B != 0, -self.B)
        Ab.add(L.row_dyn, L.xo[1:], np.eye(NX, dtype=bool), np.eye(NX))
        # --- inequality matrix (rows ≥ h)
        Gb = PatternBuilder((L.m_in, L.nz))
        self.state_slices = []
        for i, b in enumerate(self.blocks):
            nodes = L.nodes(b)
            rows = L.rows[i][nodes]
            builder = Ab if b.kind == "equality" else Gb
            rr, nn = (np.r_[rows, rows + b.rows], np.r_[nodes, nodes]) if b.kind == "band" else (rows, nodes)
            self.state_slices.append(
                builder.add(rr, L.xo[nn], np.ones((b.rows, b.state_columns(self.nq)), bool)) if b.state else None)
            if b.force_jacobian is not None:
                F = b.force_jacobian
                builder.add(rows, L.fo[nodes], F != 0, F)
                if b.kind == "band":
                    builder.add(rows + b.rows, L.fo[nodes], F != 0, -F)
            if b.slack is not None:
                self._add_slack(Gb, b, i, rr, nn)
        self.pat_A, self.pat_G = Ab.build(), Gb.build()
        # --- Hessian (block diagonal per stage)
        Pb = PatternBuilder((L.nz, L.nz))
        self.objective.register(Pb)
        self.pat_P = Pb.build()
        # --- constant pieces of the bounds
        lim = self.robot.limits
        self.x_lo = np.r_[lim.q_min, -lim.v_max, -lim.a_max]
        self.x_hi = np.r_[lim.q_max, lim.v_max, lim.a_max]

    # ---- packing -------------------------------------------------------------------------------

    def unpack(self, z: np.ndarray):
        """(X (N+1, 3 nq), U (N, nq), XI (N+1, nf), S (N+1, ns)), copies out of a flat z."""
        return self.layout.unpack(z)

    def pack(self, X, U, XI, S) -> np.ndarray:
        return self.layout.pack(X, U, XI, S)

    # ---- linearise and assemble ------------------------------------------------------------------

    def point(self, z: np.ndarray, t: float, derivatives: bool = True) -> Point:
        """The linearisation point at z for the update at time t [s] (kinematics with derivatives
        for a QP, without for a cost or a merit)."""
        X, U, XI, S = self.unpack(z)
        spheres = any(b.needs_spheres for b in self.blocks)
        ee = self.robot.ee_kinematics(*split_state(X), derivatives=derivatives,
                                      spheres=spheres)
        return Point(X, U, XI, S, ee, self.robot, t, self._tau)

    def _slack_of(self, i: int, S: np.ndarray) -> np.ndarray:
        """The slack values of block i at every node, (N+1, 1 or rows) (zeros if not softened)."""
        group = self.layout.slacks[i]
        return np.zeros((len(S), 1)) if group is None else S[:, group]

    def dynamics_defect(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """x_{k+1} − A x_k − B u_k, shape (N, 3 nq): zero on a trajectory of the model."""
        return X[1:] - X[:-1] @ self.A.T - U @ self.B.T

    def block_rows(self, p: Point):
        """Per block, at the nodes it applies to: (i, block, nodes, its first rows' indices
        (n rows,) in A or G, g (n, rows), the state Jacobian (n, rows, columns) or None, and the
        slacks (n, 1 or rows) — None for an equality)."""
        for i, blk in enumerate(self.blocks):
            nodes, rows = self.placed[i]
            at = slice(blk.first_node, None)  # the nodes first_node…N: views, not copies
            J = blk.state_jacobian(p)[at] if blk.state else None
            s = None if blk.kind == "equality" else self._slack_of(i, p.S)[at]
            yield i, blk, nodes, rows, blk.value(p)[at], J, s

    def step_bounds(self, p: Point) -> tuple[np.ndarray, np.ndarray]:
        """lb, ub (nz,) of the step: the robot's limits on the states of nodes 1…N and on the
        jerks, slacks non-negative; ±inf elsewhere."""
        L, X, U = self.layout, p.X, p.U
        lb = np.full(L.nz, -np.inf)
        ub = np.full(L.nz, np.inf)
        j_max = self.robot.limits.j_max
        lb[L.ix[1:]], ub[L.ix[1:]] = self.x_lo - X[1:], self.x_hi - X[1:]
        lb[L.iu], ub[L.iu] = -j_max - U, j_max - U
        lb[L.is_] = -p.S
        return lb, ub

    def assemble(self, p: Point, x_hat) -> QP:
        """The QP of the SQP step at p from the measured state x_hat (3 nq,)."""
        L = self.layout
        c = self.objective.model(p, self.pat_P.values)
        # constraint rows: b for equalities (A dz = b), h for inequalities (G dz ≥ h)
        b = np.zeros(L.m_eq)
        NX = 3 * self.nq
        b[:NX] = x_hat - p.X[0]
        b[L.row_dyn[:, None] + np.arange(NX)] = -self.dynamics_defect(p.X, p.U)
        h = np.zeros(L.m_in)
        for i, blk, _, rows, g, J, s in self.block_rows(p):
            pattern = self.pat_A if blk.kind == "equality" else self.pat_G
            if blk.kind == "equality":
                b[rows] = -g.ravel()
            elif blk.kind == "band":
                h[rows] = -(g + s).ravel()
                h[rows + blk.rows] = -(-g + s).ravel()
                J = None if J is None else np.concatenate([J, -J])
            else:
                h[rows] = -(g + s).ravel()
            if J is not None:
                pattern.values[self.state_slices[i]] = J.ravel()
        lb, ub = self.step_bounds(p)
        return QP(self.pat_P.matrix(), c, self.pat_A.matrix(), b, self.pat_G.matrix(), h, lb, ub)

    # ---- evaluation --------------------------------------------------------------------------------

    def cost(self, z: np.ndarray, p: Point | None = None) -> float:
        """The objective at z [dimensionless units of the weights] under the reference in force
        (p: its point, if at hand; the objective does not depend on the time, so a point made at
        any t will do)."""
        return self.objective.value(p or self.point(z, 0.0, derivatives=False))

    def merit(self, z: np.ndarray, x_hat: np.ndarray, t: float, nu: float = 1.0, p: Point | None = None) -> float:
        """L1 merit of the softened problem: cost + nu · (sum of |equality residuals| + sum of
        inequality shortfalls) for the update at time t [s], from kinematics without derivatives
        (for line searches); p: z's point for time t, if at hand (the linearisation's)."""
        p = p or self.point(z, t, derivatives=False)
        X, U = p.X, p.U
        v = np.abs(self.dynamics_defect(X, U)).sum() + np.abs(X[0] - x_hat).sum()
        for i, blk in enumerate(self.blocks):
            k0 = blk.first_node
            v += blk.shortfall(blk.value(p)[k0:], self._slack_of(i, p.S)[k0:]).sum()
        return self.cost(z, p) + nu * float(v)

    def violation(self, p: Point, x_hat=None) -> float:
        """Largest violation of the nonlinear constraints at a linearisation point (slack counted
        as violation for the inequalities: what the plan really does)."""
        X, U = p.X, p.U
        v = [np.abs(self.dynamics_defect(X, U)).max()]
        if x_hat is not None:
            v.append(np.abs(X[0] - x_hat).max())
        for blk in self.blocks:
            v.append(blk.shortfall(blk.value(p)[blk.first_node:]).max(initial=0.0))
        lim = self.robot.limits
        v.append(np.maximum(X[1:] - self.x_hi, 0).max())
        v.append(np.maximum(self.x_lo - X[1:], 0).max())
        v.append(np.maximum(np.abs(U) - lim.j_max, 0).max())
        return float(max(v))

    def evaluate(self, plan, x_hat=None) -> PlanResiduals:
        """The plan's constraint residuals (:func:`plan_residuals`)."""
        return plan_residuals(self, plan, x_hat)


class PlanResiduals(NamedTuple):
    """How well a plan meets the nonlinear problem's constraints.

    violation: largest violation of any constraint, slack counted as violation (what the plan
        really does) [the rows' units: m, m/s², rad, ...]
    cost: the objective [dimensionless units of the weights]
    balance_eq_max: max |balancing equality| over nodes 1…N (with contact scaling in the scaled
        rows' units, m/s² per √contact point, not newtons)
    centripetal_max: max |centripetal residual| the least-squares objective penalises [m/s²]
    friction_min: min friction-pyramid (or wrench-cone) row value; inf without such rows
    collision_min: min obstacle clearance [m]; inf without obstacles
    """

    violation: float
    cost: float
    balance_eq_max: float
    centripetal_max: float
    friction_min: float
    collision_min: float


def plan_residuals(tr: Transcription, plan, x_hat=None) -> PlanResiduals:
    """The constraint residuals of a plan (X, U, XI, S, made at time t0) of transcription ``tr``,
    from x̂ when given."""
    z = tr.pack(plan.X, plan.U, plan.XI, plan.S)
    p = tr.point(z, plan.t0)

    def extreme(kind, reduce, start=1, default=0.0):
        values = [reduce(np.abs(b.value(p)[start:]) if reduce is np.max else b.value(p)[start:])
                  for b in tr.blocks if type(b) in kind]
        return float(reduce(values)) if values else default

    fric = tr.block(FrictionPyramid)
    return PlanResiduals(
        violation=tr.violation(p, x_hat), cost=tr.cost(z, p),
        balance_eq_max=extreme((BalancingEquality, ForceFreeBand), np.max),
        centripetal_max=float(np.abs(tr.residual.value(p)[1:] @ tr.T_c.T).max(initial=0.0))
        if tr.objective.least_squares else 0.0,
        friction_min=float(fric.value(p).min()) if fric else extreme((WrenchCone,), np.min, default=math.inf),
        collision_min=extreme((ObstacleClearance,), np.min, default=math.inf))
