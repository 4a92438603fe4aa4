"""State estimation of a thrown ball from noisy position measurements (a Kalman filter).

State ``b = [r, v]`` (6) in the world frame with projectile dynamics ``r' = v, v' = g``. Over a
step h the discrete model is exact:

    r+ = r + h v + h² g / 2,   v+ = v + h g,

plus white acceleration noise of spectral density ``q`` [m²/s³] (the standard discretised
white-noise-acceleration covariance). Measurements are positions with isotropic noise of
standard deviation ``sigma`` [m]. The filter starts at the first measurement with the
position measured and the velocity unknown (a large prior ``v0_std`` [m/s]).

Four options reproduce the authors' filter (``docs/design.md`` §Obstacles and projectiles):
``measure_velocity`` adds a velocity measurement, the difference of consecutive positions over
their interval h, with variance ``2 sigma² / h²`` (their measurement model; with their large
process noise a position-only filter barely learns the velocity);
``process_model="per_step"`` takes the process covariance as ``h² q I`` on position and
velocity alike (their form) instead of the white-acceleration one; ``gravity_above`` applies
gravity only once a measurement has been at or above that height [m] (the ball is in flight)
and until one is at or below :data:`~upright_cli.obstacles.FORGET_BELOW`; ``nis_gate`` drops
a measurement whose normalised innovation squared ``νᵀ S⁻¹ ν`` exceeds it (14.156: the
99.73 % quantile of χ² with 3 degrees of freedom) as an outlier.
"""

from __future__ import annotations

import numpy as np

from .obstacles import FORGET_BELOW
from .vocabulary import GRAVITY_W


class BallEstimator:
    """Kalman filter for a projectile. ``update(t, z)`` with each position measurement z (3,)."""

    def __init__(self, sigma: float = 0.005, q: float = 0.1, v0_std: float = 10.0, gravity_above: float | None = None,
                 nis_gate: float | None = None, process_model: str = "acceleration", measure_velocity: bool = False):
        self.sigma, self.q, self.v0_std = sigma, q, v0_std
        self.measure_velocity = measure_velocity
        self._last: tuple[float, np.ndarray] | None = None  # previous measurement (t, z)
        self.gravity_above, self.nis_gate, self.process_model = gravity_above, nis_gate, process_model
        self.in_flight = gravity_above is None  # gravity acts (always, unless gravity_above is set)
        self.rejected = 0  # measurements dropped by the gate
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
        g = GRAVITY_W if self.in_flight else np.zeros(3)
        self.x = F @ self.x + np.r_[0.5 * h * h * g, h * g]
        if self.process_model == "per_step":
            Q = self.q * h * h * np.eye(6)
        else:
            Q = self.q * np.block([[h**3 / 3 * I, h**2 / 2 * I], [h**2 / 2 * I, h * I]])
        self.P = F @ self.P @ F.T + Q
        self.t = t

    def update(self, t: float, z: np.ndarray) -> None:
        """Fuse a position measurement z (3,) [m] taken at time t [s]."""
        z = np.asarray(z, float)
        if not self.initialised:
            self._last = (t, z)
            self.t = t
            self.x = np.r_[z, np.zeros(3)]
            self.P = np.diag(np.r_[np.full(3, self.sigma**2), np.full(3, self.v0_std**2)])
            self._flight_switch(z)
            return
        last, self._last = self._last, (t, z)
        self.predict(t)
        H = np.hstack([np.eye(3), np.zeros((3, 3))])
        S = H @ self.P @ H.T + self.sigma**2 * np.eye(3)
        nu = z - H @ self.x
        if self.nis_gate is not None and nu @ np.linalg.solve(S, nu) > self.nis_gate:
            self.rejected += 1  # an outlier: keep the prediction (the gate sees the position part)
            self._last = last
            return
        y, R = z, self.sigma**2 * np.eye(3)
        if self.measure_velocity and last is not None and t - last[0] > 1e-9:
            h = t - last[0]
            H = np.eye(6)
            y = np.r_[z, (z - last[1]) / h]
            R = np.diag(np.r_[np.full(3, self.sigma**2), np.full(3, 2 * self.sigma**2 / h**2)])
            S = H @ self.P @ H.T + R
            nu = y - H @ self.x
        K = np.linalg.solve(S, H @ self.P).T
        self.x = self.x + K @ nu
        self.P = (np.eye(6) - K @ H) @ self.P
        self._flight_switch(z)

    def _flight_switch(self, z: np.ndarray) -> None:
        """Flight starts high and ends low (hysteresis), judged on accepted measurements only,
        after the prediction to them, so a rejected outlier never switches gravity."""
        if self.gravity_above is None:
            return
        if not self.in_flight and z[2] >= self.gravity_above:
            self.in_flight = True
        elif self.in_flight and z[2] <= FORGET_BELOW:
            self.in_flight = False
