"""Clearance rows (docs/design.md §Obstacles and projectiles, §Ground and self-collision): the
robot's collision spheres against obstacles and against each other, and the tray above the
ground. All are q-only inequalities at nodes 1…N sharing the node's collision slack, which is
apart from the balancing slack so that an unavoidable collision never relaxes balancing."""

from __future__ import annotations

import numpy as np

from .base import Block, Point


class ObstacleClearance(Block):
    """``‖r_s(q) − c_o(t_k)‖ − r_s − r_o + s ≥ 0`` for every robot sphere s and obstacle o
    (obstacle-major), c_o the obstacle's centre nearest to the sphere at the node's time (a
    static sphere, a predicted projectile, or the nearest point of its predicted flight).

    obstacles: objects with ``radius`` [m] and ``nearest(t, tau, r_s, names)`` -> (N+1, S, 3)
    radii: the robot spheres' radii (S,) [m]; names: their names (S,)"""

    name = "obstacle clearance"
    slack = "collision"
    state = "q"
    needs_spheres = True

    def __init__(self, obstacles, radii: np.ndarray, names: list[str]):
        self.obstacles, self.radii, self.names = tuple(obstacles), np.asarray(radii, float), list(names)
        self.rows = len(self.radii) * len(self.obstacles)

    def _geometry(self, p: Point):
        r_s = p.spheres[0]
        for o in self.obstacles:
            diff = r_s - o.nearest(p.t, p.tau, r_s, self.names)  # (N+1, S, 3)
            dist = np.linalg.norm(diff, axis=-1)
            yield o, diff, dist

    def value(self, p: Point) -> np.ndarray:
        return np.concatenate([dist - self.radii - o.radius for o, _, dist in self._geometry(p)], axis=1)

    def state_jacobian(self, p: Point) -> np.ndarray:
        J_s = p.spheres[1]
        out = []
        for _, diff, dist in self._geometry(p):
            with np.errstate(invalid="ignore"):  # an obstacle at infinity: NaN rows, refused before solving
                n = diff / np.maximum(dist, 1e-9)[..., None]
            out.append(np.einsum("nsi,nsij->nsj", n, J_s))
        return np.concatenate(out, axis=1)


class SelfCollision(Block):
    """``‖r_i(q) − r_j(q)‖ − r_i − r_j + s ≥ 0`` for pairs of the robot's own spheres (the
    balanced objects' sphere against the links that can swing into it). pairs: (P, 2) indices."""

    name = "self-collision"
    slack = "collision"
    state = "q"
    needs_spheres = True

    def __init__(self, pairs: np.ndarray, radii: np.ndarray):
        self.pairs, self.radii = np.asarray(pairs, int).reshape(-1, 2), np.asarray(radii, float)
        self.rows = len(self.pairs)

    @classmethod
    def of(cls, robot) -> "SelfCollision":
        """The block for ``robot.self_collision``'s pairs of sphere names."""
        names = [sp.name for sp in robot.spheres]
        pairs = [(names.index(a), names.index(b)) for a, b in robot.self_collision]
        return cls(np.array(pairs, int).reshape(-1, 2), robot.sphere_radii)

    def value(self, p: Point) -> np.ndarray:
        i, j = self.pairs.T
        r_s = p.spheres[0]
        diff = r_s[:, i] - r_s[:, j]
        return np.sqrt((diff * diff).sum(-1)) - self.radii[i] - self.radii[j]

    def state_jacobian(self, p: Point) -> np.ndarray:
        i, j = self.pairs.T
        r_s, J_s = p.spheres
        diff = r_s[:, i] - r_s[:, j]
        n = diff / np.maximum(np.sqrt((diff * diff).sum(-1)), 1e-9)[..., None]
        return (n[..., None, :] @ (J_s[:, i] - J_s[:, j]))[..., 0, :]


class TrayAboveGround(Block):
    """``z_e(q) − z_min + s ≥ 0``: the tray's top surface at least ``min_height`` [m] above the
    ground (one row per node)."""

    name = "tray above ground"
    slack = "collision"
    state = "q"
    rows = 1

    def __init__(self, min_height: float):
        self.min_height = float(min_height)

    def value(self, p: Point) -> np.ndarray:
        return p.ee.r_ew_w[:, 2:3] - self.min_height

    def state_jacobian(self, p: Point) -> np.ndarray:
        return p.ee.derivatives.dr_dq[:, 2:3, :]
