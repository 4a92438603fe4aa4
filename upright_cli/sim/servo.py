"""What the joint servos are given: the commands through the tracking lag and shaken by the base
vibration, when a run has them (docs/design.md §Disturbances). The simulator's loop and the
PyBullet robot driver of the real-time server both use it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..disturbances import BaseVibration, TrackingLag


class ServoReferences:
    """The servo references of one run at the physics rate h [s].

    tracking_lag: the lag's time constant [s] (None: none); vibration: its level [m/s²] (0:
    none); seed: the run's seed; q0: the joints at the start (nq,); planar: the robot's base
    moves in the plane (the vibration shakes it, and its speed is recorded).
    """

    def __init__(self, tracking_lag: float | None, vibration: float, seed: int, h: float, q0: np.ndarray, planar: bool):
        self.h, self.planar = h, planar
        self.lag = TrackingLag(tracking_lag, h, q0) if tracking_lag is not None else None
        self.vib = BaseVibration(vibration, seed, h) if vibration > 0 else None
        self.base_speed: list[float] = []  # every physics step: the base's commanded speed [m/s]

    def references(self, step: int, t: float, v_cmd: np.ndarray, q_cmd: np.ndarray,
                   measured_q: Callable[[], np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """(v_ref, q_ref) (nq,) for physics step ``step`` at t [s] from the commanded velocity
        v_cmd and its integral q_cmd; ``measured_q()`` gives the joints now (asked only while
        the base shakes)."""
        v_ref, q_ref = self.lag.step(step, v_cmd) if self.lag is not None else (v_cmd, q_cmd)
        self.base_speed.append(float(np.hypot(v_cmd[0], v_cmd[1])) if self.planar else 0.0)
        if self.vib is not None:  # a physical disturbance of the base, not a command
            dv = self.vib.velocity(t, self.base_speed[-1])
            v_ref, q_ref = v_ref.copy(), q_ref.copy()
            v_ref[:2] += dv
            # the base's x, y servo tracks velocity alone while it shakes: its stiff position
            # term would turn the disturbance into a resonance (3x the level at the EE)
            q_ref[:2] = measured_q()[:2] + self.h * v_ref[:2]
        return v_ref, q_ref

    def observe(self, v_tray: np.ndarray) -> None:
        """The tray's velocity (3,) [m/s] after the step (the vibration adapts its gain to it)."""
        if self.vib is not None:
            self.vib.observe(v_tray, self.base_speed[-1])
