"""The robot model the MPC plans with: a triple integrator per joint (docs/design.md §Model predictive controller).

State ``x = [q, v, a]`` (3 nq), input ``u`` = joint jerk (nq), nq the robot's joints. With u
held constant over a step of length h the integrator is exact:

    q+ = q + h v + h²/2 a + h³/6 u,   v+ = v + h a + h²/2 u,   a+ = a + h u,

so ``x+ = A(h) x + B(h) u`` with no discretisation error.
"""

from __future__ import annotations

import numpy as np


def discrete_dynamics(h: float, nq: int) -> tuple[np.ndarray, np.ndarray]:
    """A (3 nq, 3 nq) and B (3 nq, nq) of the exact discretisation over a step h [s]."""
    I = np.eye(nq)
    Z = np.zeros((nq, nq))
    A = np.block([[I, h * I, h**2 / 2 * I], [Z, I, h * I], [Z, Z, I]])
    B = np.vstack([h**3 / 6 * I, h**2 / 2 * I, h * I])
    return A, B


def split_state(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, v, a), each shape (..., nq), of states x shape (..., 3 nq) (views, not copies)."""
    nq = x.shape[-1] // 3
    return x[..., :nq], x[..., nq : 2 * nq], x[..., 2 * nq :]


def integrate(x: np.ndarray, u: np.ndarray, h) -> np.ndarray:
    """States after holding jerk u for h: x shape (..., 3 nq), u shape (..., nq), h scalar or (...,)."""
    h = np.asarray(h, float)[..., None]
    q, v, a = split_state(x)
    return np.concatenate([q + h * v + h**2 / 2 * a + h**3 / 6 * u, v + h * a + h**2 / 2 * u, a + h * u], axis=-1)
