"""The kinematic robot: commands integrated exactly, no physics (docs/design.md §Runtime).

The template for a user's own driver and the fast test path: the measured velocity is the
commanded one and the position its exact integral (velocities are held between ticks, so
``q += tick · v`` is exact), kept inside the joint range the way a robot's end stops would.
"""

from __future__ import annotations

import numpy as np

from .base import Driver, DriverSetup


class KinematicDriver(Driver):
    def __init__(self, setup: DriverSetup):
        super().__init__(setup)
        self.q = np.array(setup.q0, dtype=float)
        self.v = np.zeros_like(self.q)
        self._lim = setup.robot.limits

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), self.v.copy()

    def command(self, v: np.ndarray) -> None:
        self.v = np.array(v, dtype=float)

    def advance(self) -> None:
        q = self.q + self.setup.tick * self.v
        stop = (q < self._lim.q_min) | (q > self._lim.q_max)
        self.q = np.clip(q, self._lim.q_min, self._lim.q_max)
        self.v = np.where(stop, 0.0, self.v)
