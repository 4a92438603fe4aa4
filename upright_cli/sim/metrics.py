"""The paper's object-error metric and the dropped test (docs/design.md §One control step and
the metrics).

With r(t) the CoM of an object relative to the tray in the tray frame e,
``r(t) = C_weᵀ (r_ow_w - r_ew_w)`` (3,) [m], its error is ``error(t) = ‖r(t) - r(0)‖`` [m],
tracked at every physics step; the run's error is the maximum. An object is *dropped* once its
CoM is below the tray surface or outside the tray's footprint (tray frame).
"""

from __future__ import annotations

import numpy as np

from ..arrangement import TRAY_SIDE_LENGTHS

HALF_TRAY = TRAY_SIDE_LENGTHS[0] / 2  # [m]


def object_errors(r_ew_w, C_we, coms: dict, r0_e: dict) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """Per object: ‖r(t) - r(0)‖ [m] and r(t) = C_weᵀ (r_ow_w - r_ew_w) (3,)."""
    err, rel = {}, {}
    for n, r in coms.items():
        rel[n] = C_we.T @ (r - r_ew_w)
        err[n] = float(np.linalg.norm(rel[n] - r0_e[n]))
    return err, rel


def is_dropped(r_oe_e: np.ndarray) -> bool:
    """Off the tray: CoM below the tray surface or outside its footprint (tray frame)."""
    return bool(r_oe_e[2] < 0.0 or abs(r_oe_e[0]) > HALF_TRAY or abs(r_oe_e[1]) > HALF_TRAY)


class ObjectMetrics:
    """The metrics of a run's objects as it goes: the errors of the latest physics step
    (``err``, [m]), each object's largest (``max_err``) and when each dropped (``dropped``, [s])."""

    def __init__(self, names):
        self.max_err = {n: 0.0 for n in names}
        self.err = {n: 0.0 for n in names}
        self.dropped: dict[str, float] = {}
        self.r0_e: dict[str, np.ndarray] = {}

    def start(self, r_ew_w, C_we, coms: dict) -> None:
        """r(0) of every object, from the tray pose and CoM positions (3,) [m] at the start."""
        self.r0_e = {n: C_we.T @ (r - r_ew_w) for n, r in coms.items()}
        self.err = {n: 0.0 for n in self.r0_e}

    def measure(self, t: float, r_ew_w, C_we, coms: dict) -> None:
        """The errors at t [s]; an object off the tray is dropped at t."""
        self.err, rel = object_errors(r_ew_w, C_we, coms, self.r0_e)
        for n, e in self.err.items():
            self.max_err[n] = max(self.max_err[n], e)
            if n not in self.dropped and is_dropped(rel[n]):
                self.dropped[n] = t
