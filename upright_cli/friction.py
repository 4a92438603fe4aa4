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
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False
        # the bisection asks feasibility right at the boundary: at Clarabel's default 1e-8 a
        # coefficient up to ~1e-6 below the true minimum passed as feasible (clarabel 0.11)
        self.settings.tol_feas = self.settings.tol_gap_abs = self.settings.tol_gap_rel = 1e-10

    def _cone_rows(self, mu_points: np.ndarray):
        lay = dataclasses.replace(self.layout, mu=mu_points)
        # f_n ≥ 0 where mu = 0: where mu > 0 the cone implies it, and leaving those rows out keeps
        # the problem (and the bisection's answers) exactly as without this rule
        free = self._normal[mu_points == 0]
        normal = -np.hstack([free, np.zeros((len(free), 2))])
        if self.cone == "pyramid":
            D = pyramid_matrix(lay)
            A = -np.hstack([D, np.zeros((len(D), 2))])
            return np.vstack([A, normal]), [self._clarabel.NonnegativeConeT(len(D) + len(normal))]
        rows = [normal]
        for i, mu in zip(lay.index, lay.mu):
            R = np.zeros((3, self.n_x))
            R[0, i], R[1, i + 1], R[2, i + 2] = -mu, -1.0, -1.0  # s = (mu f_n, f_t1, f_t2) ∈ SOC
            rows.append(R)
        cones = [self._clarabel.NonnegativeConeT(len(normal))] if len(normal) else []
        return np.vstack(rows), cones + [self._clarabel.SecondOrderConeT(3) for _ in rows[1:]]

    def solve(self, mu_per_contact) -> np.ndarray | None:
        """(d_x, d_y) of the least tilt balancing everything, or None if none does."""
        mu_points = np.asarray(mu_per_contact, float)[self.layout.contact]
        A_cone, cones = self._cone_rows(mu_points)
        A = self._sparse.csc_matrix(np.vstack([self.A_eq, A_cone]))
        b = np.r_[self.b_eq, np.zeros(A_cone.shape[0])]
        cones = [self._clarabel.ZeroConeT(self.n_eq)] + cones
        sol = self._clarabel.DefaultSolver(self.P, np.zeros(self.n_x), A, b, cones, self.settings).solve()
        ok = sol.status in (self._clarabel.SolverStatus.Solved, self._clarabel.SolverStatus.AlmostSolved)
        return np.array(sol.x[-2:]) if ok else None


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
    measured_ok = prob.solve([c.mu for c in arr.contacts]) is not None
    if n == 0 or prob.solve([0.0] * n) is not None:
        common = 0.0
    else:
        hi = 0.5
        while prob.solve([hi] * n) is None:
            hi *= 2
            if hi > MU_MAX:
                inf = math.inf
                return MinFriction(arr.name, cone, inf, (inf,) * n, math.nan, math.nan, measured_ok, level)
        common = _bisect(lambda t: prob.solve([t] * n) is not None, 0.0, hi)
    mus = [common] * n
    if common > 0:
        for k in range(n):
            def ok(t, k=k):
                trial = list(mus)
                trial[k] = t
                return prob.solve(trial) is not None

            mus[k] = _bisect(ok, 0.0, mus[k])
    d = prob.solve(mus)
    roll, pitch = tilt_from_d(d)
    return MinFriction(arr.name, cone, max(mus, default=0.0), tuple(mus), roll, pitch, measured_ok, level)
