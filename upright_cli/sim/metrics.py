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


def off_tray(r_oe_e: np.ndarray) -> np.ndarray:
    """Whether each CoM r_oe_e (..., 3) [m, tray frame] is off the tray: below its surface or
    outside its footprint (bool (...,))."""
    r = np.asarray(r_oe_e)
    return (r[..., 2] < 0.0) | (np.abs(r[..., 0]) > HALF_TRAY) | (np.abs(r[..., 1]) > HALF_TRAY)


def is_dropped(r_oe_e: np.ndarray) -> bool:
    """Off the tray (:func:`off_tray`) for one CoM (3,)."""
    return bool(off_tray(r_oe_e))


class ObjectMetrics:
    """The metrics of a run's objects as it goes: the errors of the latest physics step
    (``err``, [m]), each object's largest (``max_err``) and when each dropped (``dropped``, [s]).
    Computed for all objects at once (every physics step: for the seven cups, a loop over them
    was a tenth of the stand-in robot's time)."""

    def __init__(self, names):
        self.names = list(names)
        self.dropped: dict[str, float] = {}
        self._r0 = np.zeros((len(self.names), 3))  # r(0) of every object, tray frame [m]
        self._err = np.zeros(len(self.names))
        self._max = np.zeros(len(self.names))

    @property
    def err(self) -> dict[str, float]:
        return dict(zip(self.names, self._err.tolist()))

    @property
    def max_err(self) -> dict[str, float]:
        return dict(zip(self.names, self._max.tolist()))

    def _relative(self, r_ew_w, C_we, coms: dict) -> np.ndarray:
        """r(t) (n, 3) of every object: C_weᵀ (r_ow_w − r_ew_w), one row each."""
        return (np.array([coms[n] for n in self.names]).reshape(-1, 3) - r_ew_w) @ C_we

    def start(self, r_ew_w, C_we, coms: dict) -> None:
        """r(0) of every object, from the tray pose and CoM positions (3,) [m] at the start."""
        self._r0 = self._relative(r_ew_w, C_we, coms)
        self._err = np.zeros(len(self.names))

    def measure(self, t: float, r_ew_w, C_we, coms: dict) -> None:
        """The errors at t [s]; an object off the tray is dropped at t."""
        rel = self._relative(r_ew_w, C_we, coms)
        self._err = np.linalg.norm(rel - self._r0, axis=1)
        np.maximum(self._max, self._err, out=self._max)
        for i in np.flatnonzero(off_tray(rel)):
            self.dropped.setdefault(self.names[i], t)
