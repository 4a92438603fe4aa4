"""State estimation of a thrown ball from noisy position measurements (a Kalman filter).

State ``b = [r, v]`` (6) in the world frame with projectile dynamics ``r' = v, v' = g``. Over a
step h the discrete model is exact:

    r+ = r + h v + h² g / 2,   v+ = v + h g,

plus white acceleration noise of spectral density ``q`` [m²/s³] (the standard discretised
white-noise-acceleration covariance). Measurements are positions with isotropic noise of
standard deviation ``sigma`` [m]. The filter starts at the first measurement with the
position measured and the velocity unknown (a large prior ``v0_std`` [m/s]).
"""

from __future__ import annotations

import numpy as np

from .obstacles import GRAVITY_W


class BallEstimator:
    """Kalman filter for a projectile. ``update(t, z)`` with each position measurement z (3,)."""

    def __init__(self, sigma: float = 0.005, q: float = 0.1, v0_std: float = 10.0):
        self.sigma, self.q, self.v0_std = sigma, q, v0_std
        self.t: float | None = None
        self.x = np.zeros(6)
        self.P = np.eye(6)

    @property
    def initialised(self) -> bool:
        return self.t is not None

    @property
    def r(self) -> np.ndarray:
        return self.x[:3].copy()

    @property
    def v(self) -> np.ndarray:
        return self.x[3:].copy()

    def predict(self, t: float) -> None:
        """Propagate the estimate to time t [s]."""
        h = t - self.t
        if h <= 0:
            return
        I, Z = np.eye(3), np.zeros((3, 3))
        F = np.block([[I, h * I], [Z, I]])
        self.x = F @ self.x + np.r_[0.5 * h * h * GRAVITY_W, h * GRAVITY_W]
        Q = self.q * np.block([[h**3 / 3 * I, h**2 / 2 * I], [h**2 / 2 * I, h * I]])
        self.P = F @ self.P @ F.T + Q
        self.t = t

    def update(self, t: float, z: np.ndarray) -> None:
        """Fuse a position measurement z (3,) [m] taken at time t [s]."""
        z = np.asarray(z, float)
        if not self.initialised:
            self.t = t
            self.x = np.r_[z, np.zeros(3)]
            self.P = np.diag(np.r_[np.full(3, self.sigma**2), np.full(3, self.v0_std**2)])
            return
        self.predict(t)
        H = np.hstack([np.eye(3), np.zeros((3, 3))])
        S = H @ self.P @ H.T + self.sigma**2 * np.eye(3)
        K = np.linalg.solve(S, H @ self.P).T
        self.x = self.x + K @ (z - H @ self.x)
        self.P = (np.eye(6) - K @ H) @ self.P
