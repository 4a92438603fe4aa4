"""The robot model the MPC plans with: a triple integrator per joint (docs/design.md §Model predictive controller).

State ``x = [q, v, a]`` (27), input ``u`` = joint jerk (9). With u held constant over a step
of length h the integrator is exact:

    q+ = q + h v + h²/2 a + h³/6 u,   v+ = v + h a + h²/2 u,   a+ = a + h u,

so ``x+ = A(h) x + B(h) u`` with no discretisation error.
"""

from __future__ import annotations

import numpy as np

NQ = 9
NX = 3 * NQ
NU = NQ


def discrete_dynamics(h: float) -> tuple[np.ndarray, np.ndarray]:
    """A (27, 27) and B (27, 9) of the exact discretisation over a step h [s]."""
    I = np.eye(NQ)
    Z = np.zeros((NQ, NQ))
    A = np.block([[I, h * I, h**2 / 2 * I], [Z, I, h * I], [Z, Z, I]])
    B = np.vstack([h**3 / 6 * I, h**2 / 2 * I, h * I])
    return A, B


def integrate(x: np.ndarray, u: np.ndarray, h) -> np.ndarray:
    """States after holding jerk u for h: x shape (..., 27), u shape (..., 9), h scalar or (...,)."""
    h = np.asarray(h, float)[..., None]
    q, v, a = x[..., :NQ], x[..., NQ : 2 * NQ], x[..., 2 * NQ :]
    return np.concatenate([q + h * v + h**2 / 2 * a + h**3 / 6 * u, v + h * a + h**2 / 2 * u, a + h * u], axis=-1)
