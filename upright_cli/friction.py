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
from .contacts import contact_wrench_matrix, force_layout, pyramid_matrix

Cone = Literal["pyramid", "exact"]
G = 9.81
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
    """

    arrangement: str
    cone: str
    mu_min: float
    mu_per_contact: tuple[float, ...]
    roll: float
    pitch: float
    feasible_with_measured_mu: bool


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

    def _cone_rows(self, mu_points: np.ndarray):
        lay = dataclasses.replace(self.layout, mu=mu_points)
        if self.cone == "pyramid":
            D = pyramid_matrix(lay)
            A = -np.hstack([D, np.zeros((len(D), 2))])
            return A, [self._clarabel.NonnegativeConeT(len(D))]
        rows = []
        for i, mu in zip(lay.index, lay.mu):
            R = np.zeros((3, self.n_x))
            R[0, i], R[1, i + 1], R[2, i + 2] = -mu, -1.0, -1.0  # s = (mu f_n, f_t1, f_t2) ∈ SOC
            rows.append(R)
        return np.vstack(rows), [self._clarabel.SecondOrderConeT(3) for _ in rows]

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
        return MinFriction(arr.name, cone, 0.0, (0.0,) * n, 0.0, 0.0, True)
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
                return MinFriction(arr.name, cone, inf, (inf,) * n, math.nan, math.nan, measured_ok)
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
    return MinFriction(arr.name, cone, max(mus, default=0.0), tuple(mus), roll, pitch, measured_ok)
