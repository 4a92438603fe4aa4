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
        self._build_layout()
        self._build_patterns()
        self.plan_: Plan | None = None
        self._z: np.ndarray | None = None  # current iterate (the plan in force, flattened)
        self._t = 0.0  # time of the current update [s]: obstacles are predicted from it
        self._tau = np.arange(self.N + 1) * self.dt

    # ---- layout ------------------------------------------------------------------------------

    def _build_layout(self):
        bc, N = self.bc, self.N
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
        sl = self.cfg.slack
        if force_mode:
            scale = residual_scale(bc) if sl.contact_scaling else None
            self.T_f, self.T_k, self.T_c = split_equalities(bc, scale=scale)
            if self.cone:  # no forces: only the force-free rows remain as equalities
                self.T_f = np.zeros((0, bc.n_eq))
            if sl.equalities == "soft":  # the authors' model: force-free rows are a least-squares penalty
                self.T_c = np.vstack([self.T_k, self.T_c])
                self.T_k = np.zeros((0, bc.n_eq))
        else:  # upward / aligned: kinematic rows a measured (tilted) state may not meet at once
            self.T_f, self.T_k, self.T_c = np.zeros((0, bc.n_eq)), np.eye(bc.n_eq), np.zeros((0, bc.n_eq))
        self.m_beq = len(self.T_f)  # hard balancing rows per node (k ≥ 1)
        self.m_bsoft = len(self.T_k)  # softened kinematic balancing rows per node (k ≥ 1), as ± pairs
        self.m_bcen = len(self.T_c)  # centripetal rows (k ≥ 1): a least-squares penalty
        self.m_fric = bc.n_ineq if self.nf else 0  # force inequality rows per node (k ≥ 0)
        # kinematic inequality rows (k ≥ 1): aligned mode's, or the wrench-cone facets
        self.m_kin_in = bc.n_ineq if bc.mode == "aligned" else (len(self.H_cone) if self.cone else 0)
        self.n_spheres = len(self.robot.spheres)
        self.m_col = self.n_spheres * len(self.obstacles)
        self.m_gnd = int(self.cfg.min_tray_height is not None)  # tray above the ground (k ≥ 1)
        from ..robot import SELF_COLLISION_PAIRS

        names = self.sphere_names = [sp.name for sp in self.robot.spheres]
        self.self_pairs = np.array([(names.index(a), names.index(b)) for a, b in SELF_COLLISION_PAIRS
                                    if a in names and b in names]).reshape(-1, 2) if self.cfg.self_collision else \
            np.zeros((0, 2), int)
        self.m_self = len(self.self_pairs)  # arm/base vs the objects' sphere (k ≥ 1)
        # one slack per node for the balancing rows and another for the collision rows: a
        # collision that cannot be avoided must never buy a violation of the balancing rows
        self.has_bal_slack = bool(self.m_fric or self.m_bsoft or self.m_kin_in)
        # balancing slacks: one per node shared by every softened balancing row, or one per row
        # (friction rows, then force-free equality rows (one for each ± pair), then kinematic rows)
        if sl.grouping == "row":
            starts = np.cumsum((0, self.m_fric, self.m_bsoft))
            self.s_fric, self.s_bsoft, self.s_kin = (slice(int(s), int(s) + m) for s, m in
                                                     zip(starts, (self.m_fric, self.m_bsoft, self.m_kin_in)))
            self.n_sbal = self.m_fric + self.m_bsoft + self.m_kin_in
        else:  # every group shares the node's one balancing slack, column 0
            self.s_fric = self.s_bsoft = self.s_kin = slice(0, 1)
            self.n_sbal = int(self.has_bal_slack)
        self.ns = self.n_sbal + int(bool(self.m_col or self.m_gnd or self.m_self))
        stage = NX + NU + self.nf + self.ns
        self.xo = np.arange(N + 1) * stage
        self.uo = self.xo[:N] + NX
        self.fo = self.xo + np.r_[np.full(N, NX + NU), NX]
        self.so = self.fo + self.nf
        self.nz = int(self.xo[N] + NX + self.nf + self.ns)
        self.ix = self.xo[:, None] + np.arange(NX)  # (N+1, 27) positions of x_k in z
        self.iu = self.uo[:, None] + np.arange(NU)  # (N, 9)
        self.if_ = self.fo[:, None] + np.arange(self.nf)  # (N+1, nf)
        self.is_ = self.so[:, None] + np.arange(self.ns)  # (N+1, ns)
        self.sc = self.so + self.n_sbal  # column of the collision slack (if any)
        self.s_col = slice(self.n_sbal, self.ns)  # the collision slack within S (N+1, ns)
        # equality rows: init (27), then per k: balancing_k (k ≥ 1), dynamics k -> k+1; then balancing_N
        rows, r = {"bal": np.zeros(N + 1, int), "dyn": np.zeros(N, int)}, NX
        for k in range(N + 1):
            if k >= 1:
                rows["bal"][k] = r
                r += self.m_beq
            if k < N:
                rows["dyn"][k] = r
                r += NX
        self.row_bal, self.row_dyn, self.m_eq = rows["bal"], rows["dyn"], r
        # inequality rows per node: friction (k ≥ 0), kinematic (k ≥ 1), collisions (k ≥ 1)
        self.row_fric = np.zeros(N + 1, int)
        self.row_bsoft = np.zeros(N + 1, int)
        self.row_kin = np.zeros(N + 1, int)
        self.row_col = np.zeros(N + 1, int)
        self.row_gnd = np.zeros(N + 1, int)
        self.row_self = np.zeros(N + 1, int)
        r = 0
        for k in range(N + 1):
            self.row_fric[k] = r
            r += self.m_fric
            if k >= 1:
                self.row_bsoft[k] = r
                r += 2 * self.m_bsoft
                self.row_kin[k] = r
                r += self.m_kin_in
                self.row_col[k] = r
                r += self.m_col
                self.row_gnd[k] = r
                r += self.m_gnd
                self.row_self[k] = r
                r += self.m_self
        self.m_in = r

    @staticmethod
    def _add_slack(Gb, rows, so, group: slice, m: int) -> None:
        """Slack columns of m inequality rows: the shared slack (width 1) or one each."""
        width = group.stop - group.start
        mask = np.ones((m, 1), bool) if width == 1 and m > 1 else np.eye(m, dtype=bool)
        Gb.add(rows, so + group.start, mask, 1.0)

    def _build_patterns(self):
        N, dt, w = self.N, self.dt, self.cfg.weights
        ks = np.arange(1, N + 1)
        # --- equality constraint matrix
        Ab = PatternBuilder((self.m_eq, self.nz))
        Ab.add(0, self.xo[0], np.ones((NX, NX), bool) & np.eye(NX, dtype=bool), np.eye(NX))
        Ab.add(self.row_dyn, self.xo[:N], self.A != 0, -self.A)
        Ab.add(self.row_dyn, self.uo, self.B != 0, -self.B)
        Ab.add(self.row_dyn, self.xo[1:], np.eye(NX, dtype=bool), np.eye(NX))
        self.sl_bal_x = None
        if self.m_beq:
            self.sl_bal_x = Ab.add(self.row_bal[ks], self.xo[ks], np.ones((self.m_beq, NX), bool))
            if self.nf:
                Fm = -self.T_f @ self.bc.F
                Fm[np.abs(Fm) < 1e-14] = 0.0
                Ab.add(self.row_bal[ks], self.fo[ks], Fm != 0, Fm)
        self.pat_A = Ab.build()
        # --- inequality matrix (rows ≥ h)
        Gb = PatternBuilder((self.m_in, self.nz))
        if self.m_fric:
            D = self.bc.D
            Gb.add(self.row_fric, self.fo, D != 0, D)
            self._add_slack(Gb, self.row_fric, self.so, self.s_fric, self.m_fric)
        self.sl_kin = self.sl_col = self.sl_bsoft = None
        if self.m_bsoft:
            rows = np.r_[self.row_bsoft[ks], self.row_bsoft[ks] + self.m_bsoft]
            self.sl_bsoft = Gb.add(rows, np.r_[self.xo[ks], self.xo[ks]], np.ones((self.m_bsoft, NX), bool))
            self._add_slack(Gb, rows, np.r_[self.so[ks], self.so[ks]], self.s_bsoft, self.m_bsoft)
        if self.m_kin_in:
            self.sl_kin = Gb.add(self.row_kin[ks], self.xo[ks], np.ones((self.m_kin_in, NX), bool))
            self._add_slack(Gb, self.row_kin[ks], self.so[ks], self.s_kin, self.m_kin_in)
        if self.m_col:
            self.sl_col = Gb.add(self.row_col[ks], self.xo[ks], np.ones((self.m_col, NQ), bool))
            Gb.add(self.row_col[ks], self.sc[ks], np.ones((self.m_col, 1), bool), 1.0)
        self.sl_self = None
        if self.m_self:
            self.sl_self = Gb.add(self.row_self[ks], self.xo[ks], np.ones((self.m_self, NQ), bool))
            Gb.add(self.row_self[ks], self.sc[ks], np.ones((self.m_self, 1), bool), 1.0)
        self.sl_gnd = None
        if self.m_gnd:
            self.sl_gnd = Gb.add(self.row_gnd[ks], self.xo[ks], np.ones((1, NQ), bool))
            Gb.add(self.row_gnd[ks], self.sc[ks], np.ones((1, 1), bool), 1.0)
        self.pat_G = Gb.build()
        # --- Hessian (block diagonal per stage)
        Pb = PatternBuilder((self.nz, self.nz))
        nodes = np.arange(N + 1)
        # state block: dense q-block (EE tracking) or, with centripetal rows, dense 27 x 27
        self.Px_diag = dt * np.r_[np.full(NQ, w.joint_position), np.full(NQ, w.joint_velocity),
                                  np.full(NQ, w.joint_acceleration)]
        if self.m_bcen:
            self.sl_Px = Pb.add(self.xo, self.xo, np.ones((NX, NX), bool))
        else:
            self.sl_Px = Pb.add(self.xo, self.xo, np.ones((NQ, NQ), bool))
            Pb.add(self.xo + NQ, self.xo + NQ, np.eye(2 * NQ, dtype=bool), np.diag(self.Px_diag[NQ:]))
        Pb.add(self.uo, self.uo, np.eye(NU, dtype=bool), np.eye(NU) * w.jerk * dt)
        if self.nf:
            Wf = np.eye(self.nf) * w.force * dt
            Pb.add(self.fo[1:], self.fo[1:], np.eye(self.nf, dtype=bool), Wf)
            F = self.bc.F
            P0 = Wf + self.cfg.slack.initial_balance * F.T @ F
            P0[np.abs(P0) < 1e-14] = 0.0
            Pb.add(self.fo[0], self.fo[0], P0 != 0, P0)
        if self.ns:
            Pb.add(self.so, self.so, np.eye(self.ns, dtype=bool), self.cfg.slack.quadratic * np.eye(self.ns))
        del nodes
        self.pat_P = Pb.build()
        # --- constant pieces of the bounds
        lim = self.robot.limits
        self.x_lo = np.r_[lim.q_min, -lim.v_max, -lim.a_max]
        self.x_hi = np.r_[lim.q_max, lim.v_max, lim.a_max]

    # ---- packing -------------------------------------------------------------------------------

    def unpack(self, z: np.ndarray):
        """(X (N+1, 27), U (N, 9), XI (N+1, nf), S (N+1, ns)), copies out of a flat z."""
        return z[self.ix], z[self.iu], z[self.if_], z[self.is_]

    def pack(self, X, U, XI, S) -> np.ndarray:
        z = np.zeros(self.nz)
        z[self.ix], z[self.iu], z[self.if_], z[self.is_] = X, U, XI, S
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

    def _linearise(self, z: np.ndarray):
        X, U, XI, S = self.unpack(z)
        need_spheres = bool(self.m_col or self.m_self)
        ee = self.robot.ee_kinematics(X[:, :NQ], X[:, NQ : 2 * NQ], X[:, 2 * NQ :], spheres=need_spheres)
        kin = KinematicState(ee.C_we, ee.omega_e, ee.alpha_e, ee.a_e)
        lin = {"X": X, "U": U, "XI": XI, "S": S, "ee": ee, "kin": kin}
        if self.m_beq or self.m_bsoft or self.cone:
            lin["h"] = self._residual(kin, XI)
            lin["Hx"] = self._chain(self.bc.equality_jacobians(kin), ee)
        if self.cone:  # -H GI ≥ 0
            lin["g_kin"] = -lin["h"] @ self.H_cone.T
            lin["Gx_kin"] = -self.H_cone @ lin["Hx"]
        elif self.m_kin_in:
            lin["g_kin"] = self.bc.inequality(kin)
            lin["Gx_kin"] = self._chain(self.bc.inequality_jacobians(kin), ee)
        if need_spheres:
            r_s, J_s = ee.spheres
        if self.m_self:
            lin["d_self"], lin["J_self"] = self._self_distances(r_s, J_s)
        if self.m_col:
            d, Jd = [], []
            radii = self.robot.sphere_radii
            for o in self.obstacles:
                diff = r_s - o.nearest(self._t, self._tau, r_s, self.sphere_names)  # (N+1, S, 3)
                dist = np.linalg.norm(diff, axis=-1)
                n = diff / np.maximum(dist, 1e-9)[..., None]
                d.append(dist - radii - o.radius)
                Jd.append(np.einsum("nsi,nsij->nsj", n, J_s))
            lin["d_col"] = np.concatenate(d, axis=1)  # (N+1, S*O) obstacle-major
            lin["J_col"] = np.concatenate(Jd, axis=1)  # (N+1, S*O, 9)
        return lin

    def _self_distances(self, r_s, J_s=None):
        """Clearance of each self-collision pair (N+1, P) [m] and its q-Jacobian (N+1, P, 9)."""
        i, j = self.self_pairs[:, 0], self.self_pairs[:, 1]
        diff = r_s[:, i] - r_s[:, j]
        dist = np.linalg.norm(diff, axis=-1)
        radii = self.robot.sphere_radii
        d = dist - radii[i] - radii[j]
        if J_s is None:
            return d, None
        n = diff / np.maximum(dist, 1e-9)[..., None]
        return d, np.einsum("npi,npij->npj", n, J_s[:, i] - J_s[:, j])

    def _residual(self, kin, XI) -> np.ndarray:
        """Balancing equality residual h at every node (GI itself when forces are eliminated)."""
        if self.cone:
            return self.bc.gravito_inertial(kin)
        return self.bc.equality(kin, XI if self.nf else None)

    def kinematic_inequalities(self, kin) -> np.ndarray:
        """Kinematic inequality values (must be ≥ 0), shape (N+1, m_kin_in)."""
        if self.cone:
            return -self.bc.gravito_inertial(kin) @ self.H_cone.T
        return self.bc.inequality(kin)

    @staticmethod
    def _chain(J, ee) -> np.ndarray:
        """Rows' derivative with respect to x = [q, v, a], shape (N+1, rows, 27), by the chain
        rule through (theta, omega, alpha, a_e)."""
        ee = ee.derivatives
        Hq = J.theta @ ee.dtheta_dq + J.omega @ ee.domega_dq + J.alpha @ ee.dalpha_dq + J.a @ ee.da_dq
        Hv = J.omega @ ee.domega_dv + J.alpha @ ee.dalpha_dv + J.a @ ee.da_dv
        Ha = J.alpha @ ee.dalpha_da + J.a @ ee.da_da
        return np.concatenate([Hq, Hv, Ha], axis=2)

    def _assemble(self, lin, x_hat) -> QP:
        N, dt, w, sl = self.N, self.dt, self.cfg.weights, self.cfg.slack
        X, U, XI, S, ee = lin["X"], lin["U"], lin["XI"], lin["S"], lin["ee"]
        ks = slice(1, N + 1)
        # Hessian: q block dt (Wr J_rᵀ J_r + Wq I)
        Jr = ee.derivatives.dr_dq
        Pq = dt * (w.ee_position * np.einsum("nik,nil->nkl", Jr, Jr) + w.joint_position * np.eye(NQ))
        if self.m_bcen:
            Jc = self.T_c @ lin["Hx"]  # (N+1, r, 27); node 0 is fixed, its block is harmless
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
            hc = lin["h"] @ self.T_c.T
            hc[0] = 0.0
            gx = gx + sl.quadratic * np.einsum("nri,nr->ni", Jc, hc)
        c = self.pack(gx, dt * w.jerk * U, dt * w.force * XI, sl.linear + sl.quadratic * S)
        if self.nf:
            h0 = self.bc.equality(KinematicState(*(a[:1] for a in lin["kin"])), XI[:1])[0]
            c[self.fo[0] : self.fo[0] + self.nf] += -sl.initial_balance * self.bc.F.T @ h0
        # equalities
        b = np.zeros(self.m_eq)
        b[:NX] = x_hat - X[0]
        dyn = X[1:] - X[:-1] @ self.A.T - U @ self.B.T
        b[self.row_dyn[:, None] + np.arange(NX)] = -dyn
        if self.m_beq:
            self.pat_A.values[self.sl_bal_x] = (self.T_f @ lin["Hx"][ks]).ravel()
            b[(self.row_bal[ks][:, None] + np.arange(self.m_beq)).ravel()] = -(lin["h"][ks] @ self.T_f.T).ravel()
        # inequalities (G dz ≥ h)
        h = np.zeros(self.m_in)
        if self.m_fric:
            g = XI @ self.bc.D.T + S[:, self.s_fric]  # (N+1, m_fric)
            h[(self.row_fric[:, None] + np.arange(self.m_fric)).ravel()] = -g.ravel()
        if self.m_bsoft:
            Hk = self.T_k @ lin["Hx"][ks]  # (N, r, 27)
            self.pat_G.values[self.sl_bsoft] = np.concatenate([Hk, -Hk]).ravel()
            hk = lin["h"][ks] @ self.T_k.T
            sb = S[ks][:, self.s_bsoft]
            h[(self.row_bsoft[ks][:, None] + np.arange(self.m_bsoft)).ravel()] = -(hk + sb).ravel()
            h[(self.row_bsoft[ks][:, None] + self.m_bsoft + np.arange(self.m_bsoft)).ravel()] = -(-hk + sb).ravel()
        if self.m_kin_in:
            self.pat_G.values[self.sl_kin] = lin["Gx_kin"][ks].ravel()
            g = lin["g_kin"][ks] + S[ks][:, self.s_kin]
            h[(self.row_kin[ks][:, None] + np.arange(self.m_kin_in)).ravel()] = -g.ravel()
        if self.m_col:
            self.pat_G.values[self.sl_col] = lin["J_col"][ks].ravel()
            g = lin["d_col"][ks] + S[ks][:, self.s_col]
            h[(self.row_col[ks][:, None] + np.arange(self.m_col)).ravel()] = -g.ravel()
        if self.m_self:
            self.pat_G.values[self.sl_self] = lin["J_self"][ks].ravel()
            g = lin["d_self"][ks] + S[ks][:, self.s_col]
            h[(self.row_self[ks][:, None] + np.arange(self.m_self)).ravel()] = -g.ravel()
        if self.m_gnd:  # z of the tray ≥ min height
            self.pat_G.values[self.sl_gnd] = ee.derivatives.dr_dq[ks, 2, :].ravel()
            g = ee.r_ew_w[ks, 2] - self.cfg.min_tray_height + S[ks][:, self.s_col][:, 0]
            h[self.row_gnd[ks]] = -g
        # bounds on the step
        lb = np.full(self.nz, -np.inf)
        ub = np.full(self.nz, np.inf)
        j_max = self.robot.limits.j_max
        lb[self.ix[1:]], ub[self.ix[1:]] = self.x_lo - X[1:], self.x_hi - X[1:]
        lb[self.iu], ub[self.iu] = -j_max - U, j_max - U
        lb[self.is_] = -S
        return QP(self.pat_P.matrix(), c, self.pat_A.matrix(), b, self.pat_G.matrix(), h, lb, ub)

    # ---- evaluation --------------------------------------------------------------------------------

    def cost(self, z: np.ndarray, lin=None) -> float:
        """The objective at z [dimensionless units of the weights]."""
        lin = lin or self._linearise_cost_only(z)
        X, U, XI, S, ee = lin["X"], lin["U"], lin["XI"], lin["S"], lin["ee"]
        w, dt, sl = self.cfg.weights, self.dt, self.cfg.slack
        e = ee.r_ew_w - self.r_dw_w
        J = 0.5 * dt * (w.ee_position * np.sum(e**2) + w.joint_position * np.sum(X[:, :NQ] ** 2)
                        + w.joint_velocity * np.sum(X[:, NQ : 2 * NQ] ** 2) + w.joint_acceleration * np.sum(X[:, 2 * NQ :] ** 2)
                        + w.jerk * np.sum(U**2) + w.force * np.sum(XI**2))
        J += np.sum(sl.linear * S + 0.5 * sl.quadratic * S**2)
        if self.m_bcen:
            hc = self._residual(lin["kin"], XI)[1:] @ self.T_c.T
            J += 0.5 * sl.quadratic * float(np.sum(hc**2))
        if self.nf:
            h0 = self.bc.equality(KinematicState(*(a[:1] for a in lin["kin"])), XI[:1])[0]
            J += 0.5 * sl.initial_balance * float(h0 @ h0)
        return float(J)

    def _linearise_cost_only(self, z):
        X, U, XI, S = self.unpack(z)
        ee = self.robot.ee_kinematics(X[:, :NQ], X[:, NQ : 2 * NQ], X[:, 2 * NQ :], derivatives=False)
        return {"X": X, "U": U, "XI": XI, "S": S, "ee": ee, "kin": KinematicState(ee.C_we, ee.omega_e, ee.alpha_e, ee.a_e)}

    def merit(self, z: np.ndarray, x_hat: np.ndarray, nu: float = 1.0) -> float:
        """L1 merit of the softened problem: cost + nu · (sum of |equality residuals| + sum of
        inequality shortfalls), from kinematics without derivatives (for line searches)."""
        lin = self._linearise_cost_only(z)
        X, U, XI, S = lin["X"], lin["U"], lin["XI"], lin["S"]
        v = np.abs(X[1:] - X[:-1] @ self.A.T - U @ self.B.T).sum() + np.abs(X[0] - x_hat).sum()
        if self.m_beq or self.m_bsoft or self.cone:
            h = self._residual(lin["kin"], XI)[1:]
            v += np.abs(h @ self.T_f.T).sum()
            if self.m_bsoft:
                v += np.maximum(np.abs(h @ self.T_k.T) - S[1:, self.s_bsoft], 0).sum()
        if self.m_fric:
            v += np.maximum(-(XI @ self.bc.D.T + S[:, self.s_fric]), 0).sum()
        if self.m_kin_in:
            v += np.maximum(-(self.kinematic_inequalities(lin["kin"])[1:] + S[1:, self.s_kin]), 0).sum()
        if self.m_gnd:
            v += np.maximum(-(lin["ee"].r_ew_w[1:, 2] - self.cfg.min_tray_height + S[1:, self.s_col][:, 0]), 0).sum()
        if self.m_self or self.m_col:
            r_s, _ = self.robot.sphere_positions(X[:, :NQ], jacobians=False)
        if self.m_self:
            d, _ = self._self_distances(r_s)
            v += np.maximum(-(d[1:] + S[1:, self.s_col]), 0).sum()
        if self.m_col:
            radii = self.robot.sphere_radii
            for o in self.obstacles:
                d = np.linalg.norm(r_s[1:] - o.nearest(self._t, self._tau, r_s, self.sphere_names)[1:], axis=-1) \
                    - radii - o.radius
                v += np.maximum(-(d + S[1:, self.s_col]), 0).sum()
        return self.cost(z, lin) + nu * float(v)

    def violation(self, lin, x_hat=None) -> float:
        """Largest violation of the nonlinear constraints at a linearisation point (slack counted
        as violation for the inequalities: what the plan really does)."""
        X, U, XI = lin["X"], lin["U"], lin["XI"]
        v = [np.abs(X[1:] - X[:-1] @ self.A.T - U @ self.B.T).max()]
        if x_hat is not None:
            v.append(np.abs(X[0] - x_hat).max())
        if self.m_beq or self.m_bsoft or self.cone:
            v.append(np.abs(lin["h"][1:] @ np.vstack([self.T_f, self.T_k]).T).max(initial=0.0))
        if self.m_fric:
            v.append(np.maximum(-(XI @ self.bc.D.T), 0).max())
        if self.m_kin_in:
            v.append(np.maximum(-lin["g_kin"][1:], 0).max())
        if self.m_col:
            v.append(np.maximum(-lin["d_col"][1:], 0).max())
        if self.m_gnd:
            v.append(np.maximum(self.cfg.min_tray_height - lin["ee"].r_ew_w[1:, 2], 0).max())
        if self.m_self:
            v.append(np.maximum(-lin["d_self"][1:], 0).max())
        lim = self.robot.limits
        v.append(np.maximum(X[1:] - self.x_hi, 0).max())
        v.append(np.maximum(self.x_lo - X[1:], 0).max())
        v.append(np.maximum(np.abs(U) - lim.j_max, 0).max())
        return float(max(v))

    # ---- SQP -----------------------------------------------------------------------------------------

    def _sqp_step(self, z: np.ndarray, x_hat: np.ndarray):
        t0 = time.perf_counter()
        lin = self._linearise(z)
        t1 = time.perf_counter()
        qp = self._assemble(lin, x_hat)
        t2 = time.perf_counter()
        bad = non_finite_data(qp)
        if bad:  # a non-finite measurement or obstacle prediction: nothing to solve
            sol = QPSolution(None, f"rejected: QP data '{bad}' not finite", 0, 0.0)
        else:
            sol = self.solver.solve(qp)
        t3 = time.perf_counter()
        return lin, qp, sol, (t1 - t0, t2 - t1, t3 - t2)

    def warm_up(self, x0: np.ndarray) -> None:
        """Pay the one-off costs — the solver's set-up and sparsity analysis, piqp's choice of KKT
        solver — on the QP at x0, before the clock starts. The plan is left untouched."""
        z = self.initial_guess(np.asarray(x0, float))
        self.solver.solve(self._assemble(self._linearise(z), x0))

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
            lin, qp, sol, (tl, ta, ts) = self._sqp_step(z, x_hat)
            violation = self.violation(lin, x_hat)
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
        return UpdateResult(True, sol.status, sol.iterations, qp.objective(step) + self.cost(z, lin),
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
        lin = self._linearise(z)
        out = {"violation": self.violation(lin, x_hat), "cost": self.cost(z, lin)}
        if self.m_beq or self.m_bsoft or self.cone:
            h = lin["h"][1:]
            out["balance_eq_max"] = float(np.abs(h @ np.vstack([self.T_f, self.T_k]).T).max(initial=0.0))
            out["centripetal_max"] = float(np.abs(h @ self.T_c.T).max(initial=0.0))
        else:
            out["balance_eq_max"] = out["centripetal_max"] = 0.0
        if self.m_fric:
            out["friction_min"] = float((plan.XI @ self.bc.D.T).min())
        elif self.cone:
            out["friction_min"] = float(lin["g_kin"][1:].min())
        else:
            out["friction_min"] = math.inf
        out["collision_min"] = float(lin["d_col"][1:].min()) if self.m_col else math.inf
        return out

