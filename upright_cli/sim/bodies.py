"""An object's true body in a run, the one rule both engines build their objects from, and
whether a run's drawn placements start objects inside each other (docs/design.md
§Disturbances, §Two physics engines)."""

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


def placement_overlaps(arr, errors, tol: float = 1e-4) -> list[str]:
    """A warning for every two objects that a drawn placement error (``errors``, the run's
    :class:`~upright_cli.disturbances.BodyErrors`) starts inside each other
    by more than ``tol`` [m] (the engine then pushes them apart at the start, which can throw
    one off the tray: a drop the controller had no part in). Upright cylinders are compared as
    circles, everything else by the separating-axis test of their polyhedra."""
    from itertools import combinations

    from .. import geometry
    from ..shapes import SHAPES, Cylinder

    out = []
    for a, b in combinations(arr.bodies, 2):
        da, db = errors.pose_offset_e.get(a.name, np.zeros(2)), errors.pose_offset_e.get(b.name, np.zeros(2))
        if np.allclose(da, db):  # moved together (or not at all): as the file placed them
            continue
        pa, pb = SHAPES[a.shape].primitive(a.dims), SHAPES[b.shape].primitive(b.dims)
        ra, rb = a.r_oe_e + np.r_[da, 0.0], b.r_oe_e + np.r_[db, 0.0]
        upright = all(abs(abs(x.C_eo[2, 2]) - 1.0) < 1e-9 for x in (a, b))
        if isinstance(pa, Cylinder) and isinstance(pb, Cylinder) and upright:
            vertical = (pa.height + pb.height) / 2 - abs(ra[2] - rb[2])
            depth = min(pa.radius + pb.radius - float(np.linalg.norm((ra - rb)[:2])), vertical)
        else:
            A = a.poly.transformed(np.eye(3), np.r_[da, 0.0])
            B = b.poly.transformed(np.eye(3), np.r_[db, 0.0])
            depth = -geometry.separation(A, B)[0]
        if depth > tol:
            out.append(f"objects '{a.name}' and '{b.name}' start {1e3 * depth:.1f} mm inside each other after the "
                       "drawn placement error: the engine pushes them apart at the start, and a drop then is the "
                       "placement's, not the controller's (use a smaller --pose-error or another --seed)")
    return out
