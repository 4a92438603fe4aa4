"""Convex polyhedra of the tray's objects, their mass properties, and contact detection.

Every shape is a prism (a convex polygon extruded along an axis):

- cuboid ``[lx, ly, lz]``: a rectangle extruded along z;
- cylinder ``(r, h)``: for contact, the square inscribed in the base circle with its corners on
  the ±x, ±y axes at radius r (the paper's quadrilateral contact patch), extruded along z;
  its mass properties are those of the true cylinder;
- wedge ``[lx, ly, lz]``: the right triangle (-lx/2, -lz/2), (lx/2, -lz/2), (-lx/2, lz/2) in the
  xz-plane extruded along y, so the slope rises toward -x at ``atan(lz/lx)``.

A shape's *reference point* is the centre of its bounding box (for the cuboid and cylinder this
is also the centroid; the wedge's centroid is at (-lx/6, 0, -lz/6) from it). Arrangement
offsets and poses refer to the reference point.

Contacts between two touching polyhedra are found by a separating-axis test over the face
normals and edge cross products, then by clipping the two support polygons against each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Distance below which two bodies count as touching [m]: 10 µm absorbs the rounding of
#: coordinates and quaternions written to a few digits in a YAML file.
TOUCH_TOL = 1e-5


@dataclass(frozen=True)
class Polyhedron:
    """A convex polyhedron.

    vertices: corner points, shape (n, 3) [m]
    face_normals: outward unit normal of every face, shape (f, 3)
    edge_dirs: unit direction of every distinct edge direction, shape (k, 3)
    """

    vertices: np.ndarray
    face_normals: np.ndarray
    edge_dirs: np.ndarray

    def transformed(self, C: np.ndarray, r: np.ndarray) -> Polyhedron:
        """The polyhedron rotated by C (shape (3, 3)) then translated by r (shape (3,))."""
        return Polyhedron(self.vertices @ C.T + r, self.face_normals @ C.T, self.edge_dirs @ C.T)

    def halfspaces(self) -> tuple[np.ndarray, np.ndarray]:
        """H-representation ``N x <= b``: N shape (f, 3), b shape (f,)."""
        b = np.max(self.vertices @ self.face_normals.T, axis=0)
        return self.face_normals, b


def _cross2(a: np.ndarray, b: np.ndarray) -> float:
    """z component of the cross product of two 2-D vectors."""
    return a[0] * b[1] - a[1] * b[0]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def prism(polygon: np.ndarray, axis: int, length: float) -> Polyhedron:
    """Extrude a convex polygon along a coordinate axis, centred on the origin.

    polygon: counter-clockwise vertices in the plane of the other two axes (in cyclic order
        (x, y) for axis 2, (z, x) for axis 1, (y, z) for axis 0), shape (k, 2) [m]
    axis: extrusion axis index 0, 1 or 2
    length: extrusion length [m]
    """
    a, b = (axis + 1) % 3, (axis + 2) % 3  # right-handed in-plane axes
    k = len(polygon)
    verts = np.zeros((2 * k, 3))
    for i, s in enumerate((-0.5, 0.5)):
        verts[i * k : (i + 1) * k, a] = polygon[:, 0]
        verts[i * k : (i + 1) * k, b] = polygon[:, 1]
        verts[i * k : (i + 1) * k, axis] = s * length
    e_axis = np.eye(3)[axis]
    normals = [e_axis, -e_axis]
    edges = [e_axis]
    for i in range(k):
        d2 = polygon[(i + 1) % k] - polygon[i]
        d = np.zeros(3)
        d[a], d[b] = d2
        edges.append(_unit(d))
        normals.append(_unit(np.cross(d, e_axis)))  # outward for a CCW polygon
    return Polyhedron(verts, np.array(normals), np.array(edges))


def cuboid(side_lengths) -> Polyhedron:
    """Box of side lengths [lx, ly, lz] [m] centred on the origin."""
    lx, ly, lz = side_lengths
    rect = np.array([[-lx, -ly], [lx, -ly], [lx, ly], [-lx, ly]]) / 2
    return prism(rect, 2, lz)


def cylinder(radius: float, height: float) -> Polyhedron:
    """Contact polyhedron of a z-axis cylinder: the inscribed square prism, corners on ±x, ±y."""
    r = radius
    diamond = np.array([[r, 0.0], [0.0, r], [-r, 0.0], [0.0, -r]])
    return prism(diamond, 2, height)


def wedge(side_lengths) -> Polyhedron:
    """Right triangular prism in the bounding box [lx, ly, lz], slope rising toward -x."""
    lx, ly, lz = side_lengths
    # (z, x) coordinates, counter-clockwise seen from +y
    tri = np.array([[-lz, -lx], [-lz, lx], [lz, -lx]]) / 2
    if _cross2(tri[1] - tri[0], tri[2] - tri[0]) < 0:
        tri = tri[::-1]
    return prism(tri, 1, ly)


@dataclass(frozen=True)
class MassProperties:
    """Uniform-density mass properties of a shape in its own frame.

    centroid: centroid relative to the reference point, shape (3,) [m]
    inertia_unit: inertia about the centroid per unit mass, shape (3, 3) [m²]
    """

    centroid: np.ndarray
    inertia_unit: np.ndarray


def cuboid_mass_properties(side_lengths) -> MassProperties:
    """Box: I = m/12 diag(ly²+lz², lx²+lz², lx²+ly²)."""
    lx, ly, lz = side_lengths
    return MassProperties(np.zeros(3), np.diag([ly**2 + lz**2, lx**2 + lz**2, lx**2 + ly**2]) / 12)


def cylinder_mass_properties(radius: float, height: float) -> MassProperties:
    """Solid cylinder about z: I = m diag((3r²+h²)/12, (3r²+h²)/12, r²/2)."""
    ixx = (3 * radius**2 + height**2) / 12
    return MassProperties(np.zeros(3), np.diag([ixx, ixx, radius**2 / 2]))


def wedge_mass_properties(side_lengths) -> MassProperties:
    """Uniform right triangular prism (legs lx along x, lz along z, right angle at (-lx/2, -lz/2)).

    Centroid (-lx/6, 0, -lz/6). About it, per unit mass, the triangle's second moments are
    <x²> = lx²/18, <z²> = lz²/18, <xz> = -lx lz/36 (x and z anti-correlated across the
    hypotenuse), and the extrusion gives <y²> = ly²/12, <xy> = <yz> = 0. Hence
    I = diag(<y²>+<z²>, <x²>+<z²>, <x²>+<y²>) with I_xz = I_zx = -<xz> = lx lz/36.
    """
    lx, ly, lz = side_lengths
    xx, yy, zz, xz = lx**2 / 18, ly**2 / 12, lz**2 / 18, -lx * lz / 36
    inertia = np.array([[yy + zz, 0, -xz], [0, xx + zz, 0], [-xz, 0, xx + yy]])
    return MassProperties(np.array([-lx / 6, 0.0, -lz / 6]), inertia)


# --------------------------------------------------------------------------------------------
# Contact detection
# --------------------------------------------------------------------------------------------


def _candidate_axes(A: Polyhedron, B: Polyhedron) -> np.ndarray:
    """Face normals of both bodies, then the normalised cross products of their edges."""
    crosses = np.cross(A.edge_dirs[:, None, :], B.edge_dirs[None, :, :]).reshape(-1, 3)
    norms = np.linalg.norm(crosses, axis=1)
    crosses = crosses[norms > 1e-9] / norms[norms > 1e-9, None]
    return np.vstack([A.face_normals, B.face_normals, crosses])


def separation(A: Polyhedron, B: Polyhedron) -> tuple[float, np.ndarray]:
    """Largest separation of B from A over all candidate axes, and that axis.

    Returns (s, n) with n a unit vector pointing from A toward B: s > 0 means apart by at least s,
    s < 0 means the bodies penetrate by at least -s along every axis (SAT), s ≈ 0 touching.
    Face normals win ties so a face contact reports its face's normal.
    """
    axes = _candidate_axes(A, B)
    axes = np.vstack([axes, -axes])
    pa, pb = A.vertices @ axes.T, B.vertices @ axes.T  # (nA, m), (nB, m)
    seps = pb.min(axis=0) - pa.max(axis=0)
    i = int(np.argmax(seps > seps.max() - 1e-9))  # first (face-normal-first) of the near-ties
    return float(seps[i]), axes[i]


def tangent_basis(n: np.ndarray, hint: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal (t1, t2) with t1 × t2 = n; t1 is the projection of ``hint`` (default the
    x axis, the y axis where x is nearly normal) onto the plane."""
    candidates = [hint] if hint is not None else []
    candidates += [np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])]
    for c in candidates:
        t1 = c - n * (n @ c)
        if np.linalg.norm(t1) > 1e-3:
            t1 = _unit(t1)
            return t1, np.cross(n, t1)
    raise ValueError("no tangent basis")  # unreachable: x and y cannot both be normal to n


def _hull2d(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of 2-D points (monotone chain), duplicates removed."""
    pts = np.unique(np.round(points, 12), axis=0)
    if len(pts) <= 2:
        return pts

    def half(seq):
        out: list[np.ndarray] = []
        for p in seq:
            while len(out) >= 2 and _cross2(out[-1] - out[-2], p - out[-2]) <= 1e-14:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def clip_convex(subject: np.ndarray, clip: np.ndarray) -> np.ndarray:
    """Sutherland–Hodgman: the part of ``subject`` inside the convex counter-clockwise polygon
    ``clip`` (≥ 3 vertices). ``subject`` is a polygon in cyclic order, or a segment or point
    (treated as a degenerate closed polygon, so clipped points may repeat). Shapes (k, 2)."""
    out = [np.asarray(p, float) for p in subject]
    for i in range(len(clip)):
        a, b = clip[i], clip[(i + 1) % len(clip)]
        side = [_cross2(b - a, p - a) for p in out]
        pts, out = out, []
        for j, p in enumerate(pts):
            q, sp, sq = pts[(j + 1) % len(pts)], side[j], side[(j + 1) % len(pts)]
            if sp >= -1e-12:
                out.append(p)
            if (sp >= -1e-12) != (sq >= -1e-12):
                out.append(p + sp / (sp - sq) * (q - p))
        if not out:
            break
    return np.array(out).reshape(-1, 2)


@dataclass(frozen=True)
class ContactPatch:
    """Where two touching bodies meet.

    points: vertices of the overlap polygon, shape (k, 3) [m], k ≥ 1
    normal: unit normal from the first body into the second, shape (3,)
    t1, t2: tangent basis with t1 × t2 = normal, each shape (3,)
    """

    points: np.ndarray
    normal: np.ndarray
    t1: np.ndarray
    t2: np.ndarray


def contact_patch(A: Polyhedron, B: Polyhedron, tol: float = TOUCH_TOL) -> tuple[float, ContactPatch | None]:
    """Contact between A (first, below) and B (second, resting on A).

    Returns (separation, patch); patch is None unless |separation| ≤ tol.
    """
    sep, n = separation(A, B)
    if abs(sep) > tol:
        return sep, None
    t1, t2 = tangent_basis(n)
    basis = np.stack([t1, t2])  # (2, 3)
    ha = A.vertices @ n
    hb = B.vertices @ n
    sa = A.vertices[ha >= ha.max() - tol]
    sb = B.vertices[hb <= hb.min() + tol]
    plane = 0.5 * (ha.max() + hb.min())
    pa, pb = _hull2d(sa @ basis.T), _hull2d(sb @ basis.T)
    if len(pa) >= 3:
        overlap = clip_convex(pb, pa)
    elif len(pb) >= 3:
        overlap = clip_convex(pa, pb)
    else:
        return sep, None  # edge-on-edge or vertex contact: no support to balance on
    if len(overlap) == 0:
        return sep, None
    overlap = _hull2d(overlap) if len(overlap) > 2 else np.unique(np.round(overlap, 12), axis=0)
    points = overlap @ basis + plane * n
    return sep, ContactPatch(points, n, t1, t2)


def polygon_centroid(points: np.ndarray, t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """Area centroid of a planar polygon (vertex mean for a segment or point), shape (3,)."""
    if len(points) < 3:
        return points.mean(axis=0)
    basis = np.stack([t1, t2])
    p2 = points @ basis.T
    x, y = p2[:, 0], p2[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2
    c2 = np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6 * area)
    normal_part = points.mean(axis=0) - (points.mean(axis=0) @ basis.T) @ basis
    return c2 @ basis + normal_part


def rest_height(parent: Polyhedron, child_at_zero: Polyhedron, up: np.ndarray) -> float | None:
    """Largest h such that ``child_at_zero`` translated by h·up still touches ``parent``.

    This is where a child lowered along ``up`` from far above first touches its parent.
    Solved as the LP  max h  s.t.  N_p (y + h up) ≤ b_p,  N_c y ≤ b_c  over (y, h).
    Returns None when no h makes them touch (the child is not above its parent).
    """
    from scipy.optimize import linprog

    Np, bp = parent.halfspaces()
    Nc, bc = child_at_zero.halfspaces()
    A_ub = np.vstack([np.hstack([Np, (Np @ up)[:, None]]), np.hstack([Nc, np.zeros((len(Nc), 1))])])
    b_ub = np.concatenate([bp, bc])
    res = linprog(c=[0, 0, 0, -1.0], A_ub=A_ub, b_ub=b_ub, bounds=[(None, None)] * 4, method="highs")
    if res.status != 0:
        return None
    return float(res.x[3])
