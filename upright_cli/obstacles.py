"""Spherical obstacles as the controller sees them: what they are and where they will be.

Every obstacle has a ``name``, a ``radius`` [m] and ``predict(t, tau) -> (len(tau), 3)``: its
centre in the world frame at times ``t + tau`` as known to the controller at time t [s]. The MPC
calls it at every update for its nodes (tau = k dt), so moving obstacles enter the prediction
while the QP's sparsity stays fixed. An obstacle the controller does not know (yet) is
predicted at :data:`FAR`, where its constraints are inactive.

- :class:`Obstacle`: static.
- :class:`SuddenObstacle`: jumps from ``position`` to ``moves_to`` at time ``at``; the controller
  only learns the new position then (``position`` None: absent before).
- :class:`Projectile`: a ball whose state estimate (from :mod:`upright_cli.estimation`) the
  simulator hands over; predicted as a projectile, ``r(t + tau) = r + v tau + g tau² / 2``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

GRAVITY_W = np.array([0.0, 0.0, -9.81])
#: Where unknown obstacles are predicted [m]: far below the ground, every constraint inactive.
FAR = np.array([0.0, 0.0, -1.0e3])


class Obstacle(NamedTuple):
    """A static sphere: centre r_ow_w (3,) [m] in the world frame, radius [m]."""

    name: str
    r_ow_w: np.ndarray
    radius: float

    def predict(self, t: float, tau: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.r_ow_w, float), (len(tau), 3))

    def position(self, t: float) -> np.ndarray | None:
        """True centre at time t (None: not present)."""
        return np.asarray(self.r_ow_w, float)


@dataclass(frozen=True)
class SuddenObstacle:
    """A sphere at ``position`` (None: absent) that jumps to ``moves_to`` at time ``at`` [s]."""

    name: str
    radius: float
    position_before: np.ndarray | None
    moves_to: np.ndarray
    at: float

    def position(self, t: float) -> np.ndarray | None:
        return np.asarray(self.moves_to, float) if t >= self.at else (
            None if self.position_before is None else np.asarray(self.position_before, float))

    def predict(self, t: float, tau: np.ndarray) -> np.ndarray:
        p = self.position(t)  # the controller knows where it is now, not where it will jump
        return np.broadcast_to(FAR if p is None else p, (len(tau), 3))


def ballistic(r: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Projectile positions r + v tau + g tau²/2, shape (len(tau), 3) [m]."""
    tau = np.asarray(tau, float)[:, None]
    return r[None] + v[None] * tau + 0.5 * GRAVITY_W[None] * tau**2


@dataclass
class Projectile:
    """A thrown ball as the controller knows it: ``estimate`` = (t, r, v) at the last update,
    or None before the ball is seen. The simulator sets the estimate from its Kalman filter."""

    name: str
    radius: float
    estimate: tuple[float, np.ndarray, np.ndarray] | None = field(default=None)

    def predict(self, t: float, tau: np.ndarray) -> np.ndarray:
        if self.estimate is None:
            return np.broadcast_to(FAR, (len(tau), 3))
        t_e, r, v = self.estimate
        return ballistic(r, v, np.asarray(tau, float) + (t - t_e))
