"""The MPC's objective (docs/design.md §Model predictive controller, §Slack model, §Far goals):

    Σ_k dt/2 (w_r 2 ρ_L(r_e(q_k) − r_d,k) + ‖x_k − x_d,k‖²_Wx + ‖u_k − u_d,k‖²_Wu + ‖xi_k‖²_Wf)
    + Σ_k (rho_1 s_k + rho_2 s_k²/2)                      slack penalty (exact, then quadratic)
    + rho_2/2 Σ_{k≥1} ‖T_c h(x_k)‖²                        least-squares balancing rows
    + w_0/2 ‖h_0(x̂, xi_0)‖²                               node 0's balancing, on the forces alone

with the per-node reference r_d,k, x_d,k = [q_d,k, v_d,k, a_d,k] and u_d,k of
:class:`~.reference.Reference` (a goal point: r_d,k = r_d, x_d = u_d = 0), and its Gauss–Newton model for the QP: Hessian blocks per
stage (EE tracking ``dt Wr J_rᵀ J_r``, the least-squares rows ``rho_2 J_cᵀ J_c``) and the gradient.

EE tracking is the Huber function of the error e = r_e − r_d [m] with knee L
(``tracking_saturation``): ``2ρ_L(e) = ‖e‖²`` for ‖e‖ ≤ L, ``2L ‖e‖ − L²`` beyond, so its
gradient ``J_rᵀ sat_L(e)``, ``sat_L(e) = e min(1, L/‖e‖)``, pulls no harder than at distance L.
Why: the balancing rows that are a penalty (robust mode's frictionless rows among them) are
traded against that pull, so with a quadratic cost a goal twice as far buys twice the balancing
residual (docs/design.md §Far goals and the step of an update). The Hessian stays
``dt w_r J_rᵀ J_r`` beyond the knee: more curvature than Huber's own (which vanishes along e),
so a damped step, while the fixed points are Huber's (the gradient is exact).
"""

from __future__ import annotations

import numpy as np

from .constraints import BalancingResidual, Point
from .constraints.layout import Layout
from .model import split_state
from .reference import Reference


def saturated(e: np.ndarray, L: float | None) -> np.ndarray:
    """sat_L(e) = e min(1, L/‖e‖) of errors e (..., 3) [m], row by row (e itself for L None):
    the gradient of the Huber function ρ_L."""
    if L is None:
        return e
    n = np.linalg.norm(e, axis=-1, keepdims=True)
    return e * np.minimum(1.0, L / np.maximum(n, L))


def huber(e: np.ndarray, L: float | None) -> np.ndarray:
    """2 ρ_L(e) (...,) of errors e (..., 3) [m²]: ‖e‖² inside the knee L, 2 L ‖e‖ − L² beyond
    (‖e‖² everywhere for L None; twice ρ so that it is ‖e‖² where nothing saturates)."""
    n2 = np.sum(e**2, axis=-1)
    if L is None:
        return n2
    n = np.sqrt(n2)
    return np.where(n <= L, n2, 2 * L * n - L * L)


class Objective:
    """The objective of one horizon. T_c: the least-squares balancing rows (r, n_eq) applied to
    ``residual``; ref: the per-node reference it tracks (shared: changed in place between updates);
    bc: the balancing constraints (F for node 0)."""

    def __init__(self, cfg, layout: Layout, residual: BalancingResidual, T_c: np.ndarray, ref: Reference):
        self.cfg, self.L, self.residual, self.T_c = cfg, layout, residual, T_c
        self.bc = residual.bc
        self.ref = ref
        self.dt = cfg.dt
        w = cfg.weights
        nq = layout.nq
        self.Px_diag = self.dt * np.r_[np.full(nq, w.joint_position), np.full(nq, w.joint_velocity),
                                       np.full(nq, w.joint_acceleration)]

    @property
    def least_squares(self) -> bool:
        return len(self.T_c) > 0

    def register(self, Pb) -> None:
        """Register the Hessian's blocks (per stage) in a :class:`~.pattern.PatternBuilder`."""
        L, w, dt, nf = self.L, self.cfg.weights, self.dt, self.L.nf
        NQ, NX, NU = L.nq, 3 * L.nq, L.nq
        # state block: dense q-block (EE tracking) or, with least-squares rows, dense 3 nq x 3 nq
        if self.least_squares:
            self.sl_Px = Pb.add(L.xo, L.xo, np.ones((NX, NX), bool))
        else:
            self.sl_Px = Pb.add(L.xo, L.xo, np.ones((NQ, NQ), bool))
            Pb.add(L.xo + NQ, L.xo + NQ, np.eye(2 * NQ, dtype=bool), np.diag(self.Px_diag[NQ:]))
        Pb.add(L.uo, L.uo, np.eye(NU, dtype=bool), np.eye(NU) * w.jerk * dt)
        if nf and not self.residual.forces:  # loop wrenches (DR6): the same small weight at every node
            Pb.add(L.fo, L.fo, np.eye(nf, dtype=bool), np.eye(nf) * w.force * dt)
        elif nf:
            Wf = np.eye(nf) * w.force * dt
            Pb.add(L.fo[1:], L.fo[1:], np.eye(nf, dtype=bool), Wf)
            F = self.bc.F
            P0 = Wf + self.cfg.slack.initial_balance * F.T @ F
            P0[np.abs(P0) < 1e-14] = 0.0
            Pb.add(L.fo[0], L.fo[0], P0 != 0, P0)
        if L.ns:
            Pb.add(L.so, L.so, np.eye(L.ns, dtype=bool), self.cfg.slack.quadratic * np.eye(L.ns))

    def _h0(self, p: Point) -> np.ndarray:
        """Node 0's balancing residual (n_eq,) at its forces."""
        return self.bc.equality(type(p.kin)(*(a[:1] for a in p.kin)), p.XI[:1])[0]

    def model(self, p: Point, P_values: np.ndarray) -> np.ndarray:
        """Write the Hessian's per-update values into P_values (the pattern's flat vector) and
        return the gradient c (nz,) at the point."""
        L, w, sl, dt = self.L, self.cfg.weights, self.cfg.slack, self.dt
        NQ = L.nq
        c, Jr, Jc = self._gradient(p)
        Pq = dt * (w.ee_position * np.einsum("nik,nil->nkl", Jr, Jr) + w.joint_position * np.eye(NQ))
        if self.least_squares:
            Px = sl.quadratic * np.einsum("nri,nrj->nij", Jc, Jc) + np.diag(self.Px_diag)
            Px[:, :NQ, :NQ] += Pq - dt * w.joint_position * np.eye(NQ)
            P_values[self.sl_Px] = Px.ravel()
        else:
            P_values[self.sl_Px] = Pq.ravel()
        return c

    def factored(self, p: Point) -> tuple[np.ndarray, np.ndarray]:
        """The gradient c (nz,) and the state Hessian's varying part as factors: each node's
        state block is ``diag(Px_diag) + F_kᵀ F_k``, F (N+1, 3 + r, 3 nq) the EE-tracking rows
        ``√(dt w_ee) J_r`` (on q) over the least-squares rows ``√rho_2 J_c`` (r of them, if any)."""
        L, w, sl, dt = self.L, self.cfg.weights, self.cfg.slack, self.dt
        NQ = L.nq
        c, Jr, Jc = self._gradient(p)
        F = np.zeros((L.N + 1, 3 + len(self.T_c), 3 * NQ))
        F[:, :3, :NQ] = np.sqrt(dt * w.ee_position) * Jr
        if self.least_squares:
            F[:, 3:] = np.sqrt(sl.quadratic) * Jc
        return c, F

    def _gradient(self, p: Point) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """c (nz,), the EE position Jacobians J_r (N+1, 3, nq) and the least-squares rows'
        Jacobians J_c (N+1, r, 3 nq) (node 0's zero; None without such rows)."""
        L, w, sl, dt = self.L, self.cfg.weights, self.cfg.slack, self.dt
        X, U, XI, S, ee = p.X, p.U, p.XI, p.S, p.ee
        q, v, a = split_state(X)
        Jr = ee.derivatives.dr_dq
        Jc = None
        ref = self.ref
        e = saturated(ee.r_ew_w - ref.r_dw_w, self.cfg.tracking_saturation)
        gx = np.concatenate([dt * (w.ee_position * np.einsum("nik,ni->nk", Jr, e) + w.joint_position * (q - ref.q_d)),
                             dt * w.joint_velocity * (v - ref.v_d), dt * w.joint_acceleration * (a - ref.a_d)], axis=1)
        if self.least_squares:
            Jc = self.T_c @ self.residual.jacobian(p)  # (N+1, r, 3 nq); node 0 is fixed, its block is harmless
            Jc[0] = 0.0
            hc = self.residual.value(p) @ self.T_c.T
            hc[0] = 0.0
            gx = gx + sl.quadratic * np.einsum("nri,nr->ni", Jc, hc)
        c = L.pack(gx, dt * w.jerk * (U - ref.u_d[:-1]), dt * w.force * XI, sl.linear + sl.quadratic * S)
        if self.residual.forces:
            c[L.fo[0] : L.fo[0] + L.nf] += -sl.initial_balance * self.bc.F.T @ self._h0(p)
        return c, Jr, Jc

    def value(self, p: Point) -> float:
        """The objective at a point [dimensionless units of the weights]."""
        X, U, XI, S, ee = p.X, p.U, p.XI, p.S, p.ee
        w, dt, sl = self.cfg.weights, self.dt, self.cfg.slack
        ref = self.ref
        e = ee.r_ew_w - ref.r_dw_w
        q, v, a = split_state(X)
        J = 0.5 * dt * (w.ee_position * np.sum(huber(e, self.cfg.tracking_saturation))
                        + w.joint_position * np.sum((q - ref.q_d) ** 2) + w.joint_velocity * np.sum((v - ref.v_d) ** 2)
                        + w.joint_acceleration * np.sum((a - ref.a_d) ** 2)
                        + w.jerk * np.sum((U - ref.u_d[:-1]) ** 2) + w.force * np.sum(XI**2))
        J += np.sum(sl.linear * S + 0.5 * sl.quadratic * S**2)
        if self.least_squares:
            hc = self.residual.value(p)[1:] @ self.T_c.T
            J += 0.5 * sl.quadratic * float(np.sum(hc**2))
        if self.residual.forces:
            h0 = self._h0(p)
            J += 0.5 * sl.initial_balance * float(h0 @ h0)
        return float(J)
