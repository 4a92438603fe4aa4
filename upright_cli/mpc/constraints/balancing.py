"""The balancing rows (docs/design.md §Balancing, §Slack model): the Newton–Euler equalities,
the friction pyramids, wrench-cone facets and aligned mode's rows.

The equality residual h(x, xi) (one value per object wrench component) is shared: the rows the
forces can meet (``T_f h = 0``, hard), the force-free rows (``|T_k h| ≤ s``) and the least-squares
rows (``T_c h``, a penalty, see :mod:`..objective`) are projections of one evaluation, made
once per point by :class:`BalancingResidual`.
"""

from __future__ import annotations

import numpy as np

from ...balancing import BalancingConstraints
from .base import Block, Point


def chain(J, p: Point) -> np.ndarray:
    """Rows' derivative with respect to x = [q, v, a], shape (N+1, rows, 3 nq), by the chain rule
    through the EE's (theta, omega, alpha, a_e); J: :class:`~upright_cli.balancing.KinematicJacobians`
    of the rows at the point p (its kinematics with derivatives).

    One product ``[J_theta J_omega J_alpha J_a] D``, (N+1, rows, 12) @ (N+1, 12, 3 nq), with D
    the EE's derivatives stacked once per point: ten products of 3-column blocks cost ten times
    the Python overhead."""
    return np.concatenate([J.theta, J.omega, J.alpha, J.a], axis=2) @ ee_state_jacobian(p)


def ee_state_jacobian(p: Point) -> np.ndarray:
    """D (N+1, 12, 3 nq): d(theta, omega, alpha, a_e)/d[q, v, a] at p (cached on it)."""
    key = ("ee", "D")
    if key not in p.cache:
        d = p.ee.derivatives
        N, _, nq = d.dr_dq.shape
        D = np.zeros((N, 12, 3 * nq))
        D[:, 0:3, :nq] = d.dtheta_dq
        D[:, 3:6, :nq], D[:, 3:6, nq : 2 * nq] = d.domega_dq, d.domega_dv
        D[:, 6:9, :nq], D[:, 6:9, nq : 2 * nq], D[:, 6:9, 2 * nq :] = d.dalpha_dq, d.dalpha_dv, d.dalpha_da
        D[:, 9:12, :nq], D[:, 9:12, nq : 2 * nq], D[:, 9:12, 2 * nq :] = d.da_dq, d.da_dv, d.da_da
        p.cache[key] = D
    return p.cache[key]


class BalancingResidual:
    """h at every node, shape (N+1, n_eq), and dh/dx (N+1, n_eq, 3 nq), cached on the point.

    With forces (``forces``): h = GI(x) − F xi; with the forces eliminated through wrench cones:
    GI(x) itself; in the kinematic modes (upward, aligned): their equality rows."""

    def __init__(self, bc: BalancingConstraints, forces: bool, cone: bool):
        self.bc, self.forces, self.cone = bc, forces, cone

    def value(self, p: Point) -> np.ndarray:
        key = (id(self), "h")
        if key not in p.cache:
            if self.cone:
                p.cache[key] = self.bc.gravito_inertial(p.kin)
            else:
                p.cache[key] = self.bc.equality(p.kin, p.XI if self.forces else None)
        return p.cache[key]

    def jacobian(self, p: Point) -> np.ndarray:
        key = (id(self), "Hx")
        if key not in p.cache:
            p.cache[key] = chain(self.bc.equality_jacobians(p.kin), p)
        return p.cache[key]


class ResidualRows(Block):
    """Rows ``T h(x, xi)``: a projection T (rows, n_eq) of the shared balancing residual, with
    Jacobian ``T dh/dx`` (every node's 3 nq state columns)."""

    state = "x"

    def __init__(self, residual: BalancingResidual, T: np.ndarray):
        self.residual, self.T = residual, T
        self.rows = len(T)

    def value(self, p: Point) -> np.ndarray:
        return self.residual.value(p) @ self.T.T

    def state_jacobian(self, p: Point) -> np.ndarray:
        return self.T @ self.residual.jacobian(p)


class BalancingEquality(ResidualRows):
    """``T_f h(x, xi) = 0`` at nodes 1…N: the Newton–Euler rows the contact forces can meet
    (hard). T_f: (rows, n_eq); force Jacobian −T_f F."""

    name = "balancing equality"
    kind = "equality"

    def __init__(self, residual: BalancingResidual, T_f: np.ndarray):
        super().__init__(residual, T_f)
        if residual.forces:
            Fm = -T_f @ residual.bc.F
            Fm[np.abs(Fm) < 1e-14] = 0.0  # exact zeros stay out of the sparsity pattern
            self.force_jacobian = Fm


class ForceFreeBand(ResidualRows):
    """``|T_k h(x)| ≤ s`` at nodes 1…N: balancing rows no contact force can meet (the tangential
    gravito-inertial acceleration of frictionless contacts, or upward/aligned mode's equalities),
    held within the balancing slack so that a measured state that breaks them stays feasible.
    Force-free by construction: no force Jacobian."""

    name = "force-free balancing band"
    kind = "band"
    slack = "balancing"


class FrictionPyramid(Block):
    """``D xi + s ≥ 0`` at nodes 0…N: each frictional contact's inner pyramid
    ``mu f_n ∓ f_t1 ∓ f_t2 ≥ 0`` and each frictionless one's ``f_n ≥ 0``. D: (rows, n_xi)."""

    name = "friction pyramid"
    first_node = 0
    slack = "balancing"

    def __init__(self, D: np.ndarray):
        self.D = D
        self.rows = len(D)
        self.force_jacobian = D

    def value(self, p: Point) -> np.ndarray:
        return p.XI @ self.D.T


class WrenchCone(ResidualRows):
    """``−H GI(x) − Z z + s ≥ 0`` at nodes 1…N: the facets of the arrangement's contact wrench
    cone, with the forces eliminated (``balancing: cone``); z the loop wrenches of the contact
    graph, the free variables of each node (none for a tree of contacts). cone:
    :class:`~upright_cli.balancing.WrenchConeFacets`; the rows are the residual's projection by
    −H, less Z z (force Jacobian −Z)."""

    name = "wrench cone"
    slack = "balancing"

    def __init__(self, residual: BalancingResidual, cone):
        super().__init__(residual, -cone.H)
        self.H, self.Z = cone.H, cone.Z
        if cone.n_loop:
            self.force_jacobian = -cone.Z

    def value(self, p: Point) -> np.ndarray:
        g = super().value(p)
        return g - p.XI @ self.Z.T if self.Z.shape[1] else g


class AlignedNormal(Block):
    """``n_eᵀ (a_e − g_e) + s ≥ 0`` at nodes 1…N: aligned mode's tray pushing up along its
    normal (its equalities are a :class:`ForceFreeBand`)."""

    name = "aligned normal"
    slack = "balancing"
    state = "x"

    def __init__(self, bc: BalancingConstraints):
        self.bc = bc
        self.rows = bc.n_ineq

    def value(self, p: Point) -> np.ndarray:
        return self.bc.inequality(p.kin)

    def state_jacobian(self, p: Point) -> np.ndarray:
        return chain(self.bc.inequality_jacobians(p.kin), p)
