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

What the MPC keeps its collision spheres clear of is ``nearest(t, tau, r_s, names)``: for each
node and robot sphere, the obstacle point the distance row uses. For most obstacles that is the
predicted centre at the node's time. A projectile in ``path`` mode (the authors' formulation)
instead gives the point of its whole predicted flight nearest to the sphere, whatever the time,
and only for the spheres it names (the balanced objects' by default): the robot must keep the
tray out of the ball's path, not just out of where the ball will be at each node. By the
envelope theorem the distance's gradient is the same as for a fixed point there, so the row's
Jacobian is that of a static obstacle at the nearest point.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np

from .vocabulary import GRAVITY_W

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

    def nearest(self, t: float, tau: np.ndarray, r_s: np.ndarray, names=None) -> np.ndarray:
        """The obstacle point each sphere's distance row uses, shape (len(tau), S, 3) [m]."""
        return _per_node(self, t, tau, r_s)


def _per_node(o, t: float, tau: np.ndarray, r_s: np.ndarray) -> np.ndarray:
    """An obstacle's predicted centre at every node, for every sphere: (len(tau), S, 3)."""
    return np.broadcast_to(o.predict(t, tau)[:, None, :], r_s.shape)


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

    def nearest(self, t: float, tau: np.ndarray, r_s: np.ndarray, names=None) -> np.ndarray:
        return _per_node(self, t, tau, r_s)


def ballistic(r: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Projectile positions r + v tau + g tau²/2, shape (len(tau), 3) [m]."""
    tau = np.asarray(tau, float)[:, None]
    return r[None] + v[None] * tau + 0.5 * GRAVITY_W[None] * tau**2


def nearest_on_flight(r: np.ndarray, v: np.ndarray, p: np.ndarray, tau_end: float, samples: int = 48) -> np.ndarray:
    """Points of the flight ``ballistic(r, v, s)``, s in [0, tau_end], nearest to each point p
    (..., 3), shape (..., 3) [m].

    ‖b(s) - p‖² is a quartic in s: a coarse grid brackets the global minimum, then Newton steps
    on its derivative ``2 (b(s) - p) · b'(s)`` polish it, kept within the grid cell.
    """
    p = np.asarray(p, float)
    s = np.linspace(0.0, max(tau_end, 0.0), samples)
    b = ballistic(r, v, s)  # (M, 3)
    d2 = np.sum((p[..., None, :] - b) ** 2, axis=-1)  # (..., M)
    i = np.argmin(d2, axis=-1)
    h = s[1] - s[0] if samples > 1 else 0.0
    lo, hi = np.clip(s[i] - h, 0.0, tau_end), np.clip(s[i] + h, 0.0, tau_end)
    x = s[i]
    g = GRAVITY_W
    for _ in range(4):
        e = r + v * x[..., None] + 0.5 * g * x[..., None] ** 2 - p  # b(x) - p
        db = v + g * x[..., None]
        f1 = np.sum(e * db, axis=-1)
        f2 = np.sum(db * db, axis=-1) + np.sum(e * g, axis=-1)
        step = np.where(f2 > 1e-12, f1 / np.where(f2 > 1e-12, f2, 1.0), 0.0)
        x = np.clip(x - step, lo, hi)
    return r + v * x[..., None] + 0.5 * g * x[..., None] ** 2


#: A ball in flight below this height is forgotten by the controller (the authors' switch-off) [m].
FORGET_BELOW = 0.2


@dataclass
class Projectile:
    """A thrown ball as the controller knows it: ``estimate`` = (t, r, v) at the last update,
    or None before the ball is seen (or once it has fallen below :data:`FORGET_BELOW`). The
    simulator sets the estimate from its Kalman filter.

    mode: ``nodes`` — each node's distance row uses the ball's predicted centre at that node's
    time, for every robot sphere; ``path`` — the point of the ball's remaining flight (until it
    falls below FORGET_BELOW) nearest to the sphere, for the spheres in ``spheres`` only.
    """

    name: str
    radius: float
    estimate: tuple[float, np.ndarray, np.ndarray] | None = field(default=None)
    mode: Literal["nodes", "path"] = "nodes"
    spheres: tuple[str, ...] = ("objects",)

    def predict(self, t: float, tau: np.ndarray) -> np.ndarray:
        if self.estimate is None:
            return np.broadcast_to(FAR, (len(tau), 3))
        t_e, r, v = self.estimate
        return ballistic(r, v, np.asarray(tau, float) + (t - t_e))

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Predicted (r, v) at time t [s], or None when unknown."""
        if self.estimate is None:
            return None
        t_e, r, v = self.estimate
        h = t - t_e
        return r + v * h + 0.5 * GRAVITY_W * h * h, v + GRAVITY_W * h

    def nearest(self, t: float, tau: np.ndarray, r_s: np.ndarray, names=None) -> np.ndarray:
        """(len(tau), S, 3): per-node centres (``nodes``), or in ``path`` mode the flight point
        nearest to each sphere centre r_s (len(tau), S, 3) for the named spheres (FAR for the
        others and whenever the ball is unknown)."""
        if self.mode == "nodes":
            return _per_node(self, t, tau, r_s)
        out = np.broadcast_to(FAR, r_s.shape).copy()
        st = self.state(t)
        if st is None:
            return out
        r, v = st
        tau_end = time_to_height(r, v, FORGET_BELOW)
        cols = list(range(r_s.shape[1])) if names is None else [i for i, n in enumerate(names) if n in self.spheres]
        if cols:
            out[:, cols] = nearest_on_flight(r, v, r_s[:, cols], tau_end)
        return out


def time_to_height(r: np.ndarray, v: np.ndarray, z: float) -> float:
    """Time until a ball at r with velocity v, falling freely, is at height z on its way down [s]
    (0 when it is already below z)."""
    a, b, c = 0.5 * GRAVITY_W[2], v[2], r[2] - z
    disc = b * b - 4 * a * c
    if c <= 0 and b <= 0:
        return 0.0
    if disc < 0:
        return 0.0
    return float(max(0.0, (-b - np.sqrt(disc)) / (2 * a)))
