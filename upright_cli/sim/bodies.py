"""An object's true body in a run, the one rule both engines build their objects from
(docs/design.md §Disturbances, §Two physics engines)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class TrueInertial(NamedTuple):
    """An object's true body in a run (both engines build it from this).

    mass [kg]; com_o: CoM in the object frame o, shape (3,) [m]; principal: principal inertias
    about the CoM, shape (3,) [kg m²]; C_oi: their axes in o, shape (3, 3), a rotation;
    r_oe_e: the reference point's start in the tray frame e, shape (3,) [m] (the placement
    error added)."""

    mass: float
    com_o: np.ndarray
    principal: np.ndarray
    C_oi: np.ndarray
    r_oe_e: np.ndarray


def true_inertial(b, errors) -> TrueInertial:
    """The true body of object ``b`` under ``errors`` (:class:`~upright_cli.disturbances.BodyErrors`;
    None: the file's): mass and inertia × the mass factor, inertia × its own scale, CoM moved
    by the drawn and exact offsets (in o), the start moved by the placement error (in e)."""
    f = errors.mass_factor.get(b.name, 1.0) if errors is not None else 1.0
    s = errors.inertia_factor.get(b.name, 1.0) if errors is not None else 1.0
    I_o = f * s * (b.C_eo.T @ b.inertia_e @ b.C_eo)
    lam, R = np.linalg.eigh(I_o)
    if np.linalg.det(R) < 0:
        R[:, 0] *= -1
    c_o = b.C_eo.T @ (b.com_e - b.r_oe_e)
    r_oe_e = b.r_oe_e
    if errors is not None:
        c_o = c_o + errors.com_offset_o.get(b.name, np.zeros(3))
        shift = errors.pose_offset_e.get(b.name, np.zeros(2))
        r_oe_e = r_oe_e + np.array([shift[0], shift[1], 0.0])
    return TrueInertial(f * b.mass, c_o, lam, R, r_oe_e)
