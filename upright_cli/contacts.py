"""Contact forces (docs/design.md §Arrangements and contacts, §Balancing): how the forces of an
arrangement's contacts are laid out in the vector xi, the constant matrix F that maps them to
the objects' contact wrenches, and the pyramid matrix D of ``D xi ≥ 0``. Both the balancing
constraints and the minimum-friction problem are built on them.

Forces are stored in each contact's own frame: ``[f_n, f_t1, f_t2]`` for a frictional contact
(three variables) or ``[f_n]`` when mu = 0. A force acts on the contact's second body; the first
receives its opposite, so one variable per contact point serves both objects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arrangement import Arrangement


@dataclass(frozen=True)
class ContactForceLayout:
    """Where each contact point's force lives in xi.

    index: first variable of each point, shape (P,)
    dim: 1 (frictionless, f = f_n n) or 3 (``[f_n, f_t1, f_t2]``), shape (P,)
    mu: friction coefficient used by the pyramid, shape (P,)
    points: contact points in e, shape (P, 3) [m]
    basis: columns (n, t1, t2) per point, shape (P, 3, 3)
    contact: index into ``Arrangement.contacts`` per point, shape (P,)
    """

    index: np.ndarray
    dim: np.ndarray
    mu: np.ndarray
    points: np.ndarray
    basis: np.ndarray
    contact: np.ndarray

    @property
    def n_xi(self) -> int:
        return int(self.dim.sum())

    def forces_e(self, xi: np.ndarray) -> np.ndarray:
        """Force at each point in e from xi (N, n_xi) -> (N, P, 3) [N]."""
        xi = np.atleast_2d(xi)
        out = np.zeros((xi.shape[0], len(self.dim), 3))
        for p, (i, d) in enumerate(zip(self.index, self.dim)):
            out[:, p] = xi[:, i : i + d] @ self.basis[p, :, :d].T
        return out


def force_layout(arr: Arrangement, mu_per_contact, inset: bool) -> ContactForceLayout:
    """Lay out the force variables: one per point and dimension, contact by contact.

    mu_per_contact: friction coefficient of each entry of ``arr.contacts``; 0 gives scalar forces.
    inset: use the inset contact points.
    """
    index, dim, mu, points, basis, contact = [], [], [], [], [], []
    k = 0
    for ci, (c, m) in enumerate(zip(arr.contacts, mu_per_contact)):
        d = 3 if m > 0 else 1
        pts = c.points_inset if inset else c.points
        B = np.column_stack([c.normal, c.t1, c.t2])
        for p in pts:
            index.append(k)
            dim.append(d)
            mu.append(float(m))
            points.append(p)
            basis.append(B)
            contact.append(ci)
            k += d
    return ContactForceLayout(np.array(index, int), np.array(dim, int), np.array(mu), np.array(points).reshape(-1, 3),
                              np.array(basis).reshape(-1, 3, 3), np.array(contact, int))


def contact_wrench_matrix(arr: Arrangement, layout: ContactForceLayout) -> np.ndarray:
    """F, shape (6 n_obj, n_xi): contact wrench ``[Σ s f; Σ s (p - c) × f]`` on each balanced
    object (force then torque about its CoM, in e) per unit of each force variable."""
    bodies = arr.balanced_bodies
    row = {b.name: 6 * i for i, b in enumerate(bodies)}
    F = np.zeros((6 * len(bodies), layout.n_xi))
    for p in range(len(layout.dim)):
        c = arr.contacts[layout.contact[p]]
        i, d = layout.index[p], layout.dim[p]
        for name, s in ((c.second, 1.0), (c.first, -1.0)):
            if name not in row:  # the tray or a fixture: no equations of its own
                continue
            r = row[name]
            lever = layout.points[p] - arr.body(name).com_e
            cols = s * layout.basis[p, :, :d]
            F[r : r + 3, i : i + d] = cols
            F[r + 3 : r + 6, i : i + d] = np.cross(lever, cols.T).T
    return F


def pyramid_matrix(layout: ContactForceLayout) -> np.ndarray:
    """D, shape (n_ineq, n_xi): ``D xi ≥ 0`` is the inner friction pyramid of every frictional
    point (rows ``mu f_n - s1 f_t1 - s2 f_t2`` for s1, s2 = ±1) and ``f_n ≥ 0`` of every
    frictionless one."""
    rows = []
    signs = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], float)
    for i, d, mu in zip(layout.index, layout.dim, layout.mu):
        if d == 1:
            r = np.zeros(layout.n_xi)
            r[i] = 1.0
            rows.append(r)
        else:
            for s in signs:
                r = np.zeros(layout.n_xi)
                r[i], r[i + 1], r[i + 2] = mu, -s[0], -s[1]
                rows.append(r)
    return np.array(rows).reshape(-1, layout.n_xi)
