"""What the MPC's objective tracks at each node of the horizon (docs/design.md §Tasks).

The objective's tracking terms, per node k (times t_k = t + k dt):

    w_r 2 ρ_L(r_e(q_k) − r_d,k) + w_q ‖q_k − q_d,k‖² + w_v ‖v_k − v_d,k‖² + w_a ‖a_k − a_d,k‖²
    + w_u ‖u_k − u_d,k‖²

A goal point is the constant reference r_d,k = r_d with q_d = v_d = a_d = u_d = 0 (the paper's
cost: the joint weights then regularise toward zero, and w_q is 0 by default). A task sets every
node's reference before each update (:mod:`upright_cli.tasks`): a path samples r_d(t_k), a
joint-space path q_d, v_d, a_d and its jerk u_d at t_k with the task's w_q. Why all four: the
regularising weights would otherwise pull against the path's own motion — replaying a plan of
the paper's bottle with q_d alone (w_q = 10), its jerk penalty alone kept the tray 6 cm off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Reference:
    """Per-node reference of one horizon (the arrays are filled in place, so everything that
    holds them sees a new one).

    r_dw_w: tray (EE) positions, world frame, shape (N+1, 3) [m]
    q_d: joint positions, shape (N+1, nq) [rad; m for prismatic joints]
    v_d: joint velocities, shape (N+1, nq) [rad/s; m/s]
    a_d: joint accelerations, shape (N+1, nq) [rad/s²; m/s²]
    u_d: joint jerks, shape (N+1, nq) [rad/s³; m/s³] (the last node's unused: there is no u_N)
    """

    r_dw_w: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    a_d: np.ndarray
    u_d: np.ndarray

    @classmethod
    def constant(cls, r_dw_w, n_nodes: int, nq: int) -> Reference:
        """The goal point r_dw_w (3,) [m] at every one of ``n_nodes`` nodes, q_d = v_d = a_d = u_d = 0."""
        r = np.tile(np.asarray(r_dw_w, float), (n_nodes, 1))
        return cls(r, *(np.zeros((n_nodes, nq)) for _ in range(4)))

    def set(self, r_dw_w, q_d=None, v_d=None, a_d=None, u_d=None) -> None:
        """Replace the reference in place: r_dw_w (3,) (every node) or (N+1, 3) [m]; q_d, v_d,
        a_d, u_d (N+1, nq) or None (zero). Raises ValueError on a wrong shape or a non-finite
        entry (and then changes nothing)."""
        given = (("r_dw_w", r_dw_w, self.r_dw_w), ("q_d", q_d, self.q_d), ("v_d", v_d, self.v_d), ("a_d", a_d, self.a_d),
                 ("u_d", u_d, self.u_d))
        for name, value, target in given:
            a = np.zeros_like(target) if value is None else np.asarray(value, float)
            if a.shape not in (target.shape, target.shape[1:]) or not np.all(np.isfinite(a)):
                raise ValueError(f"reference {name}: expected finite numbers of shape {target.shape} (got "
                                 f"shape {a.shape}{'' if np.all(np.isfinite(a)) else ', not finite'})")
        for _, value, target in given:
            target[:] = 0.0 if value is None else value
