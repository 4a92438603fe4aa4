"""Minimum statically-feasible friction coefficients of an arrangement (docs/design.md §Minimum statically-feasible friction, paper §II-C).

At rest the balancing equations read ``F xi = M (-g_e)`` with ``g_e = C_weᵀ g`` the only place
the orientation enters. Write the tray's up direction in e as ``u = C_weᵀ e_z ∝ (d_x, d_y, 1)``.
Because the force cones are cones, the feasible set is invariant to scaling (xi, u) together,
so ``F xi = 9.81 M (d_x, d_y, 1)`` with d free is *exactly* "some tray tilt (below 90°) and some
forces balance everything". For fixed friction coefficients this is convex — linear with the
inner pyramids, a second-order cone program with exact circular cones — and Clarabel decides
it. The non-convexity in the orientation is gone; what remains is the bilinear ``mu · f_n``,
which is quasi-convex in mu and handled by bisection:

1. the smallest common coefficient t* for which some tilt balances everything (minimising the
   largest coefficient shares friction between the contacts as evenly as possible);
2. then, contact pair by contact pair in file order, the smallest coefficient of that pair with
   the others capped at their current values. Each step keeps a feasible point, so the final
   per-pair values are *jointly* feasible — robust mode can use them together.

Each bisection step asks for the largest margin s by which all friction rows can hold
(:meth:`StaticFeasibility.margin`; balancing iff s ≥ 0) rather than for feasibility, and each
value found is raised by :data:`MU_MARGIN`, so that no later question sits exactly on an
earlier boundary (docs/design.md §Minimum statically-feasible friction says why).

The cones hold ``f_n ≥ 0`` at mu = 0 by rows of their own: the pyramid's rows and the circular
cone ``‖f_t‖ ≤ mu f_n`` imply it only for mu > 0, and at mu = 0 nothing else would stop a
"balance" from pulling the object down at one edge (negative normal forces).

Separately, :func:`level_balance` asks whether the arrangement can rest on a *level* tray at
all, with friction unbounded (only ``f_n ≥ 0``): no coefficient helps an object whose weight,
with whatever rests on it, acts outside its support — it tips. Such an arrangement cannot be
placed on the tray at home; the tilted problem above may still have a solution (the tray held
at that tilt, the objects in a possibly unstable equilibrium), which is reported beside the
verdict.

The tilt reported is the least tilt that balances everything at the final coefficients, as
roll and pitch with ``C_we = R_y(pitch) R_x(roll)`` (yaw is irrelevant), so
``u = (-sin pitch, sin roll cos pitch, cos roll cos pitch)``.
Minimum values use the inset contact points, as robust mode does.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .arrangement import Arrangement
from .contacts import ContactForceLayout, contact_wrench_matrix, force_layout, pyramid_matrix
from .feasibility import fit_forces
from .vocabulary import GRAVITY_W

Cone = Literal["pyramid", "exact"]
G = -float(GRAVITY_W[2])  # [m/s²], the one gravity of vocabulary
#: Bisection stops when the bracket on a coefficient is narrower than this.
MU_TOL = 1e-9
#: Added to each coefficient the bisection finds (not to an exact 0), so that the next contact's
#: problem is not held on the boundary of this one's: there the set of balancing tilts can be a
#: single tilt, and the solver's round-off decides it (seen: 0.083 for a contact that needs 0,
#: on one CPU and not another). Far below any friction that can be measured.
MU_MARGIN = 1e-8
#: Weight of ½|(xi, d)|² in the margin LP's cost (forces [N], tilt [-]): it keeps the
#: solution set bounded, and lowers s* (never raises it) by half of it times |(xi, d)|² at most.
MARGIN_REGULARISATION = 1e-10
#: Above this no friction coefficient makes the arrangement balance at rest.
MU_MAX = 1e3


@dataclass(frozen=True)
class MinFriction:
    """Result of :func:`minimum_friction`.

    mu_min: largest per-pair minimum (inf when nothing balances it at rest)
    mu_per_contact: minimum per entry of ``arrangement.contacts`` (inf when impossible)
    roll, pitch: tray tilt found [rad] (nan when impossible)
    feasible_with_measured_mu: some tilt balances everything with the measured coefficients
    level: whether the arrangement can rest on a level tray at any mu (:func:`level_balance`)
    """

    arrangement: str
    cone: str
    mu_min: float
    mu_per_contact: tuple[float, ...]
    roll: float
    pitch: float
    feasible_with_measured_mu: bool
    level: LevelBalance

    @property
    def balanceable(self) -> bool:
        """The objects can be placed at rest on the level tray (with enough friction)."""
        return self.level.balanceable


@dataclass(frozen=True)
class LevelBalance:
    """Result of :func:`level_balance`.

    balanceable: some contact forces with normal forces ≥ 0 (friction unbounded) hold every
        object at rest on the level tray
    tipping: the objects that no such forces hold, in file order (empty when balanceable)
    unbalanced: the closest forces' residual on each of those objects, shape (len(tipping),)
        [N and N m mixed, the rows of its Newton–Euler equations]
    """

    balanceable: bool
    tipping: tuple[str, ...] = ()
    unbalanced: tuple[float, ...] = ()

    @property
    def reason(self) -> str:
        """Why not, in one sentence ("" when balanceable)."""
        if self.balanceable:
            return ""
        names = ", ".join(f"'{n}'" for n in self.tipping) or "the objects"
        return (f"{names} would tip over, the weight (with whatever rests on it) acting outside the support; "
                "only contact forces that pull (normal force < 0) would hold it")


def normal_rows(layout: ContactForceLayout) -> np.ndarray:
    """N, shape (P, n_xi): ``N xi ≥ 0`` is ``f_n ≥ 0`` at every contact point."""
    N = np.zeros((len(layout.index), layout.n_xi))
    N[np.arange(len(layout.index)), layout.index] = 1.0
    return N


#: Fraction of the objects' total weight below which the level fit's residual on an object counts
#: as solver round-off rather than tipping (only used to name the objects).
LEVEL_RESIDUAL_TOL = 1e-6


def level_balance(arr: Arrangement) -> LevelBalance:
    """Whether some contact forces push (``f_n ≥ 0``, tangential forces unbounded: any mu) and
    hold every balanced object at rest on a level tray: ``F xi = M (-g)`` exactly
    (:func:`~upright_cli.feasibility.fit_forces`). For a single object on the tray this is the
    CoM above the convex hull of its contact points. When they cannot, the objects named are
    those the closest such forces leave unbalanced by more than :data:`LEVEL_RESIDUAL_TOL` of
    the total weight."""
    bodies = arr.balanced_bodies
    if not bodies or not arr.contacts:
        return LevelBalance(bool(not bodies))
    layout = force_layout(arr, [1.0] * len(arr.contacts), inset=True)  # 3-D forces everywhere
    F = contact_wrench_matrix(arr, layout)
    b = np.zeros(F.shape[0])
    for i, body in enumerate(bodies):
        b[6 * i + 2] = G * body.mass  # at rest on a level tray: m (a - g) = (0, 0, m g), no torque
    D = normal_rows(layout)
    if fit_forces(F, D, b, exact=True).found[0]:
        return LevelBalance(True)
    fit = fit_forces(F, D, b, exact=False)
    per_object = np.linalg.norm((b - F @ fit.xi[0]).reshape(-1, 6), axis=1)
    weight = G * sum(body.mass for body in bodies)
    bad = np.flatnonzero(per_object > LEVEL_RESIDUAL_TOL * weight)
    return LevelBalance(False, tuple(bodies[i].name for i in bad), tuple(float(per_object[i]) for i in bad))


class StaticFeasibility:
    """Decides, for given per-contact coefficients, whether some tilt and forces balance the
    arrangement at rest. Matrices that do not depend on mu are built once."""

    def __init__(self, arr: Arrangement, cone: Cone = "pyramid"):
        import clarabel
        from scipy import sparse

        self._clarabel, self._sparse = clarabel, sparse
        self.arr, self.cone = arr, cone
        self.layout = force_layout(arr, [1.0] * len(arr.contacts), inset=True)  # all 3-D forces
        n_xi = self.layout.n_xi
        self._normal = normal_rows(self.layout)
        F = contact_wrench_matrix(arr, self.layout)
        M = np.zeros((F.shape[0], 3))
        for i, b in enumerate(arr.balanced_bodies):
            M[6 * i : 6 * i + 3] = b.mass * np.eye(3)
        self.n_eq = F.shape[0]
        self.A_eq = np.hstack([F, -G * M[:, :2]])
        self.b_eq = G * M[:, 2]
        self.n_x = n_xi + 2
        # least tilt among feasible points; a tiny force weight keeps the QP strictly convex
        self.P = sparse.diags(np.r_[np.full(n_xi, 1e-8), 1.0, 1.0]).tocsc()
        # the margin LP's forces and tilt are otherwise free in directions the cost does not
        # see, where Clarabel has called a feasible LP primal infeasible (clarabel 0.11)
        self._P_margin = sparse.diags(np.r_[np.full(self.n_x, MARGIN_REGULARISATION), 0.0]).tocsc()
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False
        # the bisection asks feasibility right at the boundary: at Clarabel's default 1e-8 a
        # coefficient up to ~1e-6 below the true minimum passed as feasible (clarabel 0.11)
        self.settings.tol_feas = self.settings.tol_gap_abs = self.settings.tol_gap_rel = 1e-10

    def _cone_rows(self, mu_points: np.ndarray):
        """The cone rows on x = (xi, d) for the coefficients of the points: ``A x + z = 0``, z in
        ``cones``, shape (m, n_x); and e (m,), 1 on the rows whose z is a friction margin (a
        pyramid face ``mu f_n - ±f_t1 - ±f_t2``, a circular cone's ``mu f_n``, or ``f_n`` of a
        frictionless point), 0 elsewhere. A frictionless point's ``f_t = 0`` are equalities:
        written as the pyramid's four faces they would leave no interior at all."""
        cl = self._clarabel
        lay = dataclasses.replace(self.layout, mu=mu_points)
        free = mu_points == 0
        zero = np.zeros((0, self.n_x))
        for i in lay.index[free]:
            rows = np.zeros((2, self.n_x))
            rows[0, i + 1] = rows[1, i + 2] = 1.0  # f_t1 = f_t2 = 0
            zero = np.vstack([zero, rows])
        # f_n ≥ 0 where mu = 0: where mu > 0 the cone implies it
        nonneg = -np.hstack([self._normal[free], np.zeros((int(free.sum()), 2))])
        soc = []
        if self.cone == "pyramid":
            D = pyramid_matrix(lay)[np.repeat(~free, 4)]  # four faces per point (all are 3-D here)
            nonneg = np.vstack([nonneg, -np.hstack([D, np.zeros((len(D), 2))])])
        else:
            for i, mu in zip(lay.index[~free], lay.mu[~free]):
                R = np.zeros((3, self.n_x))
                R[0, i], R[1, i + 1], R[2, i + 2] = -mu, -1.0, -1.0  # z = (mu f_n, f_t1, f_t2) ∈ SOC
                soc.append(R)
        cones = [cl.ZeroConeT(len(zero))] if len(zero) else []
        cones += [cl.NonnegativeConeT(len(nonneg))] if len(nonneg) else []
        cones += [cl.SecondOrderConeT(3) for _ in soc]
        e = np.r_[np.zeros(len(zero)), np.ones(len(nonneg)), np.tile([1.0, 0.0, 0.0], len(soc))]
        return np.vstack([zero, nonneg, *soc]), cones, e

    def margin(self, mu_per_contact) -> tuple[float, np.ndarray | None]:
        """(s*, d): the largest s [N] such that some tilt and forces balance everything with every
        friction margin (``_cone_rows``' e) at least s, and that tilt's (d_x, d_y).

        The coefficients balance the arrangement iff s* ≥ 0. Unlike the yes/no of a feasibility
        problem, this LP (an SOCP with circular cones) always has an interior, so it solves to
        Clarabel's full accuracy right at the boundary, where s* crosses 0 continuously.
        -inf and None when the solver fails (counted as not balancing)."""
        cl, sp = self._clarabel, self._sparse
        mu_points = np.asarray(mu_per_contact, float)[self.layout.contact]
        A_cone, cones, e = self._cone_rows(mu_points)
        n = self.n_x + 1  # (xi, d, s)
        cap = np.zeros((1, n))
        cap[0, -1] = 1.0  # s ≤ the weight: bounded however far the coefficients exceed the need
        A = sp.csc_matrix(np.vstack([np.hstack([self.A_eq, np.zeros((self.n_eq, 1))]),
                                     np.hstack([A_cone, e[:, None]]), cap]))
        b = np.r_[self.b_eq, np.zeros(len(A_cone)), np.abs(self.b_eq).sum()]
        q = np.zeros(n)
        q[-1] = -1.0
        sol = cl.DefaultSolver(self._P_margin, q, A, b, [cl.ZeroConeT(self.n_eq), *cones, cl.NonnegativeConeT(1)],
                               self.settings).solve()
        if sol.status not in (cl.SolverStatus.Solved, cl.SolverStatus.AlmostSolved):
            return -math.inf, None
        x = np.array(sol.x)
        return float(x[-1]), x[-3:-1]

    def feasible(self, mu_per_contact) -> bool:
        """Some tilt and forces balance everything with these per-contact coefficients."""
        return self.margin(mu_per_contact)[0] >= 0.0

    def solve(self, mu_per_contact) -> np.ndarray | None:
        """(d_x, d_y) of the least tilt balancing everything, or None if none does."""
        s_star, d_margin = self.margin(mu_per_contact)
        if s_star < 0.0:
            return None
        mu_points = np.asarray(mu_per_contact, float)[self.layout.contact]
        A_cone, cones, _ = self._cone_rows(mu_points)
        A = self._sparse.csc_matrix(np.vstack([self.A_eq, A_cone]))
        b = np.r_[self.b_eq, np.zeros(A_cone.shape[0])]
        cones = [self._clarabel.ZeroConeT(self.n_eq), *cones]
        sol = self._clarabel.DefaultSolver(self.P, np.zeros(self.n_x), A, b, cones, self.settings).solve()
        ok = sol.status in (self._clarabel.SolverStatus.Solved, self._clarabel.SolverStatus.AlmostSolved)
        # at the boundary the set may be a single tilt, where the least-tilt QP can stall: then
        # the margin LP's tilt is that one
        return np.array(sol.x[-2:]) if ok else d_margin


def _bisect(feasible, lo: float, hi: float) -> float:
    """Smallest value in [lo, hi] for which ``feasible`` holds (assumed monotone, true at hi)."""
    if feasible(lo):
        return lo
    while hi - lo > MU_TOL:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return hi


def tilt_from_d(d: np.ndarray) -> tuple[float, float]:
    """(roll, pitch) [rad] of the tray whose up direction in e is ∝ (d_x, d_y, 1)."""
    u = np.r_[d, 1.0] / math.hypot(d[0], d[1], 1.0)
    u[np.abs(u) < 1e-12] = 0.0  # solver round-off, not a tilt
    return math.atan2(u[1], u[2]) + 0.0, -math.asin(u[0]) + 0.0


def minimum_friction(arr: Arrangement, cone: Cone = "pyramid") -> MinFriction:
    """Minimum statically-feasible friction coefficient of every contact pair of ``arr``."""
    n = len(arr.contacts)
    if not arr.balanced_bodies:  # only fixtures: nothing rests on friction, at any tilt
        return MinFriction(arr.name, cone, 0.0, (0.0,) * n, 0.0, 0.0, True, LevelBalance(True))
    level = level_balance(arr)
    prob = StaticFeasibility(arr, cone)
    measured_ok = prob.feasible([c.mu for c in arr.contacts])
    if n == 0 or prob.feasible([0.0] * n):
        common = 0.0
    else:
        hi = 0.5
        while not prob.feasible([hi] * n):
            hi *= 2
            if hi > MU_MAX:
                inf = math.inf
                return MinFriction(arr.name, cone, inf, (inf,) * n, math.nan, math.nan, measured_ok, level)
        common = _bisect(lambda t: prob.feasible([t] * n), 0.0, hi) + MU_MARGIN
    mus = [common] * n
    if common > 0:
        for k in range(n):
            def ok(t, k=k):
                trial = list(mus)
                trial[k] = t
                return prob.feasible(trial)

            found = _bisect(ok, 0.0, mus[k])
            mus[k] = found if found == 0.0 else min(found + MU_MARGIN, mus[k])
    d = prob.solve(mus)
    roll, pitch = tilt_from_d(d)
    return MinFriction(arr.name, cone, max(mus, default=0.0), tuple(mus), roll, pitch, measured_ok, level)
