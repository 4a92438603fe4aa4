"""Whole-body MPC with balancing constraints, solved by real-time SQP (docs/design.md §Model predictive controller, paper §II-D).

Decision variables, ordered stage by stage (what piqp's multistage KKT solver needs):
``z = [x_0, u_0, xi_0, s_0,  x_1, u_1, xi_1, s_1,  …,  x_N, xi_N, s_N]`` with state
``x = [q, v, a]`` (27), jerk ``u`` (9), contact forces ``xi`` (per the balancing mode) and up to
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
  one full SQP step (a real-time iteration); :meth:`MPC.plan` iterates to convergence.
- EE tracking uses the Gauss–Newton Hessian ``dt J_rᵀ J_r``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ..arrangement import Arrangement
from ..balancing import KinematicState, balancing_constraints, contact_wrench_cone, residual_scale, split_equalities
from ..errors import UprightError
from .config import ControllerConfig
from .model import NQ, NU, NX, discrete_dynamics, integrate
from .constraints import (AlignedNormal, BalancingEquality, BalancingResidual, ForceFreeBand, FrictionPyramid,
                          ObstacleClearance, Point, SelfCollision, TrayAboveGround, WrenchCone, build_layout)
from .pattern import PatternBuilder
from .qp import QP, QPSolution, make_solver


def non_finite_data(qp: QP) -> str:
    """Which part of ``qp`` holds NaN or ±inf where only finite numbers make sense ("" if none;
    the bounds lb, ub may be infinite but not NaN). Solvers differ on such data — piqp drops a
    row whose bound is NaN and reports success — so it is never handed to one."""
    for name in ("c", "b", "h"):
        if not np.all(np.isfinite(getattr(qp, name))):
            return name
    for name in ("P", "A", "G"):
        if not np.all(np.isfinite(getattr(qp, name).data)):
            return name
    for name in ("lb", "ub"):
        if np.isnan(getattr(qp, name)).any():
            return name
    return ""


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
    lo, hi = np.isfinite(qp.lb), np.isfinite(qp.ub)
    over = np.concatenate([(qp.lb - z)[lo] - rtol * (1 + np.abs(qp.lb[lo])),
                           (z - qp.ub)[hi] - rtol * (1 + np.abs(qp.ub[hi]))])
    if over.size and over.max() > 0:
        return f"rejected: solution breaks a bound (a robot limit) by {over.max():.3g}"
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
    t_linearise, t_assemble, t_solve: wall time of each stage [s]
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

    @property
    def t_total(self) -> float:
        return self.t_linearise + self.t_assemble + self.t_solve


@dataclass(frozen=True)
class Plan:
    """A solved trajectory starting at time t0 [s]: states X (N+1, 27), jerks U (N, 9),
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
            return integrate(self.X[N], np.zeros(NU), tau - N * self.dt)
        return integrate(self.X[k], self.U[k], tau - k * self.dt)

    def command(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(jerk, acceleration, velocity) commands at time t, each shape (9,)."""
        N = len(self.U)
        k = int(np.clip(math.floor((t - self.t0) / self.dt), 0, N - 1))
        x = self.state(t)
        u = self.U[k] if t - self.t0 < N * self.dt else np.zeros(NU)
        return u, x[2 * NQ :], x[NQ : 2 * NQ]


class MPC:
    """The balancing MPC for one robot, arrangement, goal and configuration.

    robot: :class:`upright_cli.robot.RobotModel`
    r_dw_w: goal EE position in the world, shape (3,) [m]
    obstacles: spheres the robot's collision spheres must stay clear of (anything with name,
        radius and ``nearest(t, tau, r_s, names)``, see :mod:`upright_cli.obstacles`)
    mu_min: robust-mode friction per contact (computed from the arrangement when None)
    """

    def __init__(self, robot, arrangement: Arrangement, config: ControllerConfig, r_dw_w, obstacles=(), mu_min=None,
                 solver: str | None = None):
        self.robot, self.arr, self.cfg = robot, arrangement, config
        self.r_dw_w = np.asarray(r_dw_w, float)
        self.obstacles = tuple(obstacles)
        self.N, self.dt = config.n_nodes, config.dt
        self.A, self.B = discrete_dynamics(self.dt)
        self.bc = balancing_constraints(arrangement, config.mode, mu_min)
        self.solver_name = solver or config.solver
        self.solver = make_solver(self.solver_name, config.qp_tolerance, stages=self.N + 1)
        self.blocks = self._build_blocks()
        self.m_bcen = len(self.T_c)  # least-squares balancing rows per node (k ≥ 1), a penalty
        self.layout = build_layout(self.N, self.nf, self.blocks, config.slack.grouping)
        self.nz, self.ns = self.layout.nz, self.layout.ns
        self._t = 0.0  # time of the current update [s]: obstacles are predicted from it
        self._tau = np.arange(self.N + 1) * self.dt
        self._build_patterns()
        self.plan_: Plan | None = None
        self._z: np.ndarray | None = None  # current iterate (the plan in force, flattened)

    # ---- blocks and layout ---------------------------------------------------------------------

    def _build_blocks(self) -> list:
        """The constraint blocks of this mode, configuration and scene, in row order."""
        bc, sl = self.bc, self.cfg.slack
        force_mode = bc.mode in ("full", "robust")
        self.H_cone = None
        if force_mode and self.cfg.balancing != "forces":
            try:
                self.H_cone = contact_wrench_cone(bc)
            except UprightError:
                if self.cfg.balancing == "cone":
                    raise
        self.cone = self.H_cone is not None
        self.nf = bc.n_xi if force_mode and not self.cone else 0
        # balancing equalities: rows the forces can always meet stay hard; the purely kinematic,
        # possibly redundant rest is softened (see balancing.split_equalities)
        if force_mode:
            scale = residual_scale(bc) if sl.contact_scaling else None
            T_f, T_k, self.T_c = split_equalities(bc, scale=scale)
            if self.cone:  # no forces: only the force-free rows remain as equalities
                T_f = np.zeros((0, bc.n_eq))
            if sl.equalities == "soft":  # the authors' model: force-free rows are a least-squares penalty
                self.T_c = np.vstack([T_k, self.T_c])
                T_k = np.zeros((0, bc.n_eq))
        else:  # upward / aligned: kinematic rows a measured (tilted) state may not meet at once
            T_f, T_k, self.T_c = np.zeros((0, bc.n_eq)), np.eye(bc.n_eq), np.zeros((0, bc.n_eq))
        self.residual = BalancingResidual(bc, forces=bool(self.nf), cone=self.cone)
        from ..robot import SELF_COLLISION_PAIRS

        names = self.sphere_names = [sp.name for sp in self.robot.spheres]
        radii = self.robot.sphere_radii
        pairs = [(names.index(a), names.index(b)) for a, b in SELF_COLLISION_PAIRS if a in names and b in names]
        candidates = [
            BalancingEquality(self.residual, T_f),
            FrictionPyramid(bc.D) if self.nf else None,
            ForceFreeBand(self.residual, T_k),
            AlignedNormal(bc) if bc.mode == "aligned" else WrenchCone(self.residual, self.H_cone) if self.cone else None,
            ObstacleClearance(self.obstacles, radii, names) if self.obstacles else None,
            TrayAboveGround(self.cfg.min_tray_height) if self.cfg.min_tray_height is not None else None,
            SelfCollision(np.array(pairs).reshape(-1, 2), radii) if self.cfg.self_collision else None,
        ]
        return [b for b in candidates if b is not None and b.rows > 0]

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
        N, dt, w, L = self.N, self.dt, self.cfg.weights, self.layout
        # --- equality constraint matrix: the initial state, the dynamics, the equality blocks
        Ab = PatternBuilder((L.m_eq, L.nz))
        Ab.add(0, L.xo[0], np.eye(NX, dtype=bool), np.eye(NX))
        Ab.add(L.row_dyn, L.xo[:N], self.A != 0, -self.A)
        Ab.add(L.row_dyn, L.uo, self.B != 0, -self.B)
        Ab.add(L.row_dyn, L.xo[1:], np.eye(NX, dtype=bool), np.eye(NX))
        # --- inequality matrix (rows ≥ h)
        Gb = PatternBuilder((L.m_in, L.nz))
        self._state_slices = []
        for i, b in enumerate(self.blocks):
            nodes = L.nodes(b)
            rows = L.rows[i][nodes]
            builder = Ab if b.kind == "equality" else Gb
            rr, nn = (np.r_[rows, rows + b.rows], np.r_[nodes, nodes]) if b.kind == "band" else (rows, nodes)
            self._state_slices.append(
                builder.add(rr, L.xo[nn], np.ones((b.rows, b.state_columns), bool)) if b.state_columns else None)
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
        # state block: dense q-block (EE tracking) or, with least-squares balancing rows, dense 27 x 27
        self.Px_diag = dt * np.r_[np.full(NQ, w.joint_position), np.full(NQ, w.joint_velocity),
                                  np.full(NQ, w.joint_acceleration)]
        if self.m_bcen:
            self.sl_Px = Pb.add(L.xo, L.xo, np.ones((NX, NX), bool))
        else:
            self.sl_Px = Pb.add(L.xo, L.xo, np.ones((NQ, NQ), bool))
            Pb.add(L.xo + NQ, L.xo + NQ, np.eye(2 * NQ, dtype=bool), np.diag(self.Px_diag[NQ:]))
        Pb.add(L.uo, L.uo, np.eye(NU, dtype=bool), np.eye(NU) * w.jerk * dt)
        if self.nf:
            Wf = np.eye(self.nf) * w.force * dt
            Pb.add(L.fo[1:], L.fo[1:], np.eye(self.nf, dtype=bool), Wf)
            F = self.bc.F
            P0 = Wf + self.cfg.slack.initial_balance * F.T @ F
            P0[np.abs(P0) < 1e-14] = 0.0
            Pb.add(L.fo[0], L.fo[0], P0 != 0, P0)
        if L.ns:
            Pb.add(L.so, L.so, np.eye(L.ns, dtype=bool), self.cfg.slack.quadratic * np.eye(L.ns))
        self.pat_P = Pb.build()
        # --- constant pieces of the bounds
        lim = self.robot.limits
        self.x_lo = np.r_[lim.q_min, -lim.v_max, -lim.a_max]
        self.x_hi = np.r_[lim.q_max, lim.v_max, lim.a_max]

    # ---- packing -------------------------------------------------------------------------------

    def unpack(self, z: np.ndarray):
        """(X (N+1, 27), U (N, 9), XI (N+1, nf), S (N+1, ns)), copies out of a flat z."""
        L = self.layout
        return z[L.ix], z[L.iu], z[L.if_], z[L.is_]

    def pack(self, X, U, XI, S) -> np.ndarray:
        L = self.layout
        z = np.zeros(L.nz)
        z[L.ix], z[L.iu], z[L.if_], z[L.is_] = X, U, XI, S
        return z

    def initial_guess(self, x0: np.ndarray) -> np.ndarray:
        """Hold x0 over the horizon with zero jerk; forces that balance the objects at x0."""
        X = np.tile(x0, (self.N + 1, 1))
        U = np.zeros((self.N, NU))
        XI = np.zeros((self.N + 1, self.nf))
        if self.nf:
            ee = self.robot.ee_kinematics(x0[:NQ], x0[NQ : 2 * NQ], x0[2 * NQ :], derivatives=False)
            kin = KinematicState(ee.C_we, ee.omega_e, ee.alpha_e, ee.a_e)
            xi = self.bc.static_forces(kin)
            if xi is None:  # not balanceable here: least-squares forces are the best start
                xi = np.linalg.lstsq(self.bc.F, self.bc.gravito_inertial(kin)[0], rcond=None)[0][None]
            XI[:] = xi[0]
        return self.pack(X, U, XI, np.zeros((self.N + 1, self.ns)))

    def shifted(self, plan: Plan, t: float) -> np.ndarray:
        """Warm start at time t: the plan sampled at t + k dt (jerk held; forces interpolated)."""
        N, dt = self.N, self.dt
        tau = t - plan.t0 + np.arange(N + 1) * dt
        j = np.clip(np.floor(tau / dt + 1e-9).astype(int), 0, N)
        sigma = tau - j * dt
        Uext = np.vstack([plan.U, np.zeros((1, NU))])
        X = integrate(plan.X[j], Uext[j], sigma)
        U = Uext[j[:N]]
        jn = np.minimum(j + 1, N)
        frac = np.clip(sigma / dt, 0, 1)[:, None]
        XI = plan.XI[j] + frac * (plan.XI[jn] - plan.XI[j])
        return self.pack(X, U, XI, np.zeros((N + 1, self.ns)))

    # ---- linearise and assemble ------------------------------------------------------------------

    def _point(self, z: np.ndarray, derivatives: bool = True) -> Point:
        """The linearisation point at z (kinematics with derivatives for a QP, without for a
        cost or a merit)."""
        X, U, XI, S = self.unpack(z)
        spheres = derivatives and any(b.needs_spheres for b in self.blocks)
        ee = self.robot.ee_kinematics(X[:, :NQ], X[:, NQ : 2 * NQ], X[:, 2 * NQ :], derivatives=derivatives,
                                      spheres=spheres)
        return Point(X, U, XI, S, ee, self.robot, self._t, self._tau)


    def _slack_of(self, i: int, S: np.ndarray) -> np.ndarray:
        """The slack values of block i at every node, (N+1, 1 or rows) (zeros if not softened)."""
        group = self.layout.slacks[i]
        return np.zeros((len(S), 1)) if group is None else S[:, group]

    def _assemble(self, p: Point, x_hat) -> QP:
        N, dt, w, sl, L = self.N, self.dt, self.cfg.weights, self.cfg.slack, self.layout
        X, U, XI, S, ee = p.X, p.U, p.XI, p.S, p.ee
        # Hessian: q block dt (Wr J_rᵀ J_r + Wq I)
        Jr = ee.derivatives.dr_dq
        Pq = dt * (w.ee_position * np.einsum("nik,nil->nkl", Jr, Jr) + w.joint_position * np.eye(NQ))
        if self.m_bcen:
            Jc = self.T_c @ self.residual.jacobian(p)  # (N+1, r, 27); node 0 is fixed, its block is harmless
            Jc[0] = 0.0
            Px = sl.quadratic * np.einsum("nri,nrj->nij", Jc, Jc) + np.diag(self.Px_diag)
            Px[:, :NQ, :NQ] += Pq - dt * w.joint_position * np.eye(NQ)
            self.pat_P.values[self.sl_Px] = Px.ravel()
        else:
            self.pat_P.values[self.sl_Px] = Pq.ravel()
        # gradient
        e = ee.r_ew_w - self.r_dw_w
        gx = np.concatenate([dt * (w.ee_position * np.einsum("nik,ni->nk", Jr, e) + w.joint_position * X[:, :NQ]),
                             dt * w.joint_velocity * X[:, NQ : 2 * NQ], dt * w.joint_acceleration * X[:, 2 * NQ :]], axis=1)
        if self.m_bcen:
            hc = self.residual.value(p) @ self.T_c.T
            hc[0] = 0.0
            gx = gx + sl.quadratic * np.einsum("nri,nr->ni", Jc, hc)
        c = self.pack(gx, dt * w.jerk * U, dt * w.force * XI, sl.linear + sl.quadratic * S)
        if self.nf:
            h0 = self.bc.equality(KinematicState(*(a[:1] for a in p.kin)), XI[:1])[0]
            c[L.fo[0] : L.fo[0] + self.nf] += -sl.initial_balance * self.bc.F.T @ h0
        # constraint rows: b for equalities (A dz = b), h for inequalities (G dz ≥ h)
        b = np.zeros(L.m_eq)
        b[:NX] = x_hat - X[0]
        dyn = X[1:] - X[:-1] @ self.A.T - U @ self.B.T
        b[L.row_dyn[:, None] + np.arange(NX)] = -dyn
        h = np.zeros(L.m_in)
        for i, blk in enumerate(self.blocks):
            nodes = L.nodes(blk)
            rows = (L.rows[i][nodes][:, None] + np.arange(blk.rows)).ravel()
            g = blk.value(p)[nodes]
            pattern = self.pat_A if blk.kind == "equality" else self.pat_G
            J = blk.state_jacobian(p)[nodes] if blk.state_columns else None
            if blk.kind == "equality":
                b[rows] = -g.ravel()
            elif blk.kind == "band":
                s = self._slack_of(i, S)[nodes]
                h[rows] = -(g + s).ravel()
                h[rows + blk.rows] = -(-g + s).ravel()
                J = None if J is None else np.concatenate([J, -J])
            else:
                h[rows] = -(g + self._slack_of(i, S)[nodes]).ravel()
            if J is not None:
                pattern.values[self._state_slices[i]] = J.ravel()
        # bounds on the step
        lb = np.full(L.nz, -np.inf)
        ub = np.full(L.nz, np.inf)
        j_max = self.robot.limits.j_max
        lb[L.ix[1:]], ub[L.ix[1:]] = self.x_lo - X[1:], self.x_hi - X[1:]
        lb[L.iu], ub[L.iu] = -j_max - U, j_max - U
        lb[L.is_] = -S
        return QP(self.pat_P.matrix(), c, self.pat_A.matrix(), b, self.pat_G.matrix(), h, lb, ub)

    # ---- evaluation --------------------------------------------------------------------------------

    def cost(self, z: np.ndarray, p: Point | None = None) -> float:
        """The objective at z [dimensionless units of the weights]."""
        p = p or self._point(z, derivatives=False)
        X, U, XI, S, ee = p.X, p.U, p.XI, p.S, p.ee
        w, dt, sl = self.cfg.weights, self.dt, self.cfg.slack
        e = ee.r_ew_w - self.r_dw_w
        J = 0.5 * dt * (w.ee_position * np.sum(e**2) + w.joint_position * np.sum(X[:, :NQ] ** 2)
                        + w.joint_velocity * np.sum(X[:, NQ : 2 * NQ] ** 2) + w.joint_acceleration * np.sum(X[:, 2 * NQ :] ** 2)
                        + w.jerk * np.sum(U**2) + w.force * np.sum(XI**2))
        J += np.sum(sl.linear * S + 0.5 * sl.quadratic * S**2)
        if self.m_bcen:
            hc = self.residual.value(p)[1:] @ self.T_c.T
            J += 0.5 * sl.quadratic * float(np.sum(hc**2))
        if self.nf:
            h0 = self.bc.equality(KinematicState(*(a[:1] for a in p.kin)), XI[:1])[0]
            J += 0.5 * sl.initial_balance * float(h0 @ h0)
        return float(J)

    def merit(self, z: np.ndarray, x_hat: np.ndarray, nu: float = 1.0) -> float:
        """L1 merit of the softened problem: cost + nu · (sum of |equality residuals| + sum of
        inequality shortfalls), from kinematics without derivatives (for line searches)."""
        p = self._point(z, derivatives=False)
        X, U = p.X, p.U
        v = np.abs(X[1:] - X[:-1] @ self.A.T - U @ self.B.T).sum() + np.abs(X[0] - x_hat).sum()
        for i, blk in enumerate(self.blocks):
            k0 = blk.first_node
            v += blk.shortfall(blk.value(p)[k0:], self._slack_of(i, p.S)[k0:]).sum()
        return self.cost(z, p) + nu * float(v)

    def violation(self, p: Point, x_hat=None) -> float:
        """Largest violation of the nonlinear constraints at a linearisation point (slack counted
        as violation for the inequalities: what the plan really does)."""
        X, U = p.X, p.U
        v = [np.abs(X[1:] - X[:-1] @ self.A.T - U @ self.B.T).max()]
        if x_hat is not None:
            v.append(np.abs(X[0] - x_hat).max())
        for blk in self.blocks:
            v.append(blk.shortfall(blk.value(p)[blk.first_node:]).max(initial=0.0))
        lim = self.robot.limits
        v.append(np.maximum(X[1:] - self.x_hi, 0).max())
        v.append(np.maximum(self.x_lo - X[1:], 0).max())
        v.append(np.maximum(np.abs(U) - lim.j_max, 0).max())
        return float(max(v))

    # ---- SQP -----------------------------------------------------------------------------------------

    def _sqp_step(self, z: np.ndarray, x_hat: np.ndarray):
        t0 = time.perf_counter()
        p = self._point(z)
        t1 = time.perf_counter()
        qp = self._assemble(p, x_hat)
        t2 = time.perf_counter()
        bad = non_finite_data(qp)
        if bad:  # a non-finite measurement or obstacle prediction: nothing to solve
            sol = QPSolution(None, f"rejected: QP data '{bad}' not finite", 0, 0.0)
        else:
            sol = self.solver.solve(qp)
        t3 = time.perf_counter()
        return p, qp, sol, (t1 - t0, t2 - t1, t3 - t2)

    def warm_up(self, x0: np.ndarray) -> None:
        """Pay the one-off costs — the solver's set-up and sparsity analysis, piqp's choice of KKT
        solver — on the QP at x0, before the clock starts. The plan is left untouched."""
        z = self.initial_guess(np.asarray(x0, float))
        self.solver.solve(self._assemble(self._point(z), x0))

    def update(self, t: float, x_hat: np.ndarray, line_search: bool = False) -> UpdateResult:
        """One real-time SQP iteration from the measured state x̂ = [q, v, a] (27,) at time t [s].

        Takes the full step (the real-time iteration) unless ``line_search``, which halves the
        step until the L1 merit (:meth:`merit`) does not increase. Never raises on a solver
        failure: the result says what happened and the previous plan stays in force.
        """
        x_hat = np.asarray(x_hat, float)
        self._t = t
        z = self.shifted(self.plan_, t) if self.plan_ is not None else self.initial_guess(x_hat)
        try:
            p, qp, sol, (tl, ta, ts) = self._sqp_step(z, x_hat)
            violation = self.violation(p, x_hat)
        except Exception as exc:  # numerical trouble anywhere must not kill a running robot
            return UpdateResult(False, f"error: {type(exc).__name__}: {exc}", 0, math.nan, math.nan, math.nan,
                                0.0, 0.0, 0.0, 0.0)
        problem = "" if sol.success else sol.status
        if sol.success:
            problem = unsafe_solution(qp, sol.x, self.cfg.qp_tolerance)
        if problem:
            kept = self.cost(self._z) if self._z is not None else math.nan
            return UpdateResult(False, problem, sol.iterations, kept, math.nan, violation, 0.0, tl, ta, ts)
        step = sol.x
        if line_search:
            m0 = self.merit(z, x_hat)
            for _ in range(10):
                if self.merit(z + step, x_hat) <= m0 + 1e-12 * abs(m0):
                    break
                step = 0.5 * step
        z_new = z + step
        self._z = z_new
        dX, dU, _, _ = self.unpack(step)
        step_max = max(np.abs(dX).max(), np.abs(dU).max())
        X, U, XI, S = self.unpack(z_new)
        self.plan_ = Plan(t, self.dt, X, U, XI, S)
        return UpdateResult(True, sol.status, sol.iterations, qp.objective(step) + self.cost(z, p),
                            float(S.max(initial=0.0)), violation, float(step_max), tl, ta, ts)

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

    def evaluate(self, plan: Plan, x_hat=None) -> dict:
        """Constraint residuals of a plan: max balancing equality |h| (k ≥ 1; with contact
        scaling in the scaled rows' units, m/s² per √contact point, not newtons), min inequality
        value, min collision distance, and the largest limit violation."""
        z = self.pack(plan.X, plan.U, plan.XI, plan.S)
        p = self._point(z)
        out = {"violation": self.violation(p, x_hat), "cost": self.cost(z, p)}

        def extreme(kind, reduce, start=1, default=0.0):
            values = [reduce(np.abs(b.value(p)[start:]) if reduce is np.max else b.value(p)[start:])
                      for b in self.blocks if type(b) in kind]
            return float(reduce(values)) if values else default

        out["balance_eq_max"] = extreme((BalancingEquality, ForceFreeBand), np.max)
        out["centripetal_max"] = float(np.abs(self.residual.value(p)[1:] @ self.T_c.T).max(initial=0.0)) \
            if self.m_bcen else 0.0
        fric = self.block(FrictionPyramid)
        out["friction_min"] = float(fric.value(p).min()) if fric else extreme((WrenchCone,), np.min, default=math.inf)
        out["collision_min"] = extreme((ObstacleClearance,), np.min, default=math.inf)
        return out
