"""The object shapes an arrangement may use, each defined once (docs/design.md §Arrangements and
contacts): the fields it takes, its contact polyhedron, its uniform-density mass properties and
the primitive every viewer and the simulator draw it as (a box, a z-axis cylinder, or a convex
mesh). Adding a shape is one class here; arrangement, sim, replay and the Foxglove scene work
from the primitive, never from the shape's name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from . import geometry


@dataclass(frozen=True)
class Box:
    """A box of side lengths ``size`` (3,) [m] centred on the origin."""

    size: tuple[float, float, float]


@dataclass(frozen=True)
class Cylinder:
    """A cylinder along z centred on the origin: radius, height [m]."""

    radius: float
    height: float


@dataclass(frozen=True, eq=False)
class Mesh:
    """A convex mesh about the origin: vertices (n, 3) [m] and triangles (T, 3) of vertex
    indices, each wound counter-clockwise seen from outside (viewers that cull back faces show
    them)."""

    vertices: np.ndarray
    triangles: np.ndarray

    @classmethod
    def hull(cls, vertices) -> Mesh:
        """The convex hull of vertices (n, 3), every face wound outward."""
        from scipy.spatial import ConvexHull

        v = np.asarray(vertices, float)
        tri = ConvexHull(v).simplices.copy()
        n = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
        inward = np.einsum("ij,ij->i", n, v[tri[:, 0]] - v.mean(axis=0)) < 0
        tri[inward] = tri[inward][:, ::-1]
        return cls(v, tri)

    def face_normals(self) -> np.ndarray:
        """Outward unit normal of every triangle, shape (T, 3)."""
        v, t = self.vertices, self.triangles
        n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        return n / np.linalg.norm(n, axis=1, keepdims=True)


Primitive = Box | Cylinder | Mesh


class Shape:
    """One shape: ``fields`` it takes from an object's spec, and from its dimensions ``dims``
    (the fields' values, flattened) its polyhedron, mass properties and primitive."""

    name: ClassVar[str]
    fields: ClassVar[tuple[str, ...]]

    def dims(self, spec) -> tuple[float, ...]:
        """The dimensions [m] from an object's spec (its ``fields``, flattened)."""
        out: list[float] = []
        for key in self.fields:
            value = getattr(spec, key)
            out.extend(value if isinstance(value, (list, tuple)) else [value])
        return tuple(float(x) for x in out)

    def polyhedron(self, dims) -> geometry.Polyhedron:
        raise NotImplementedError

    def mass_properties(self, dims) -> geometry.MassProperties:
        raise NotImplementedError

    def primitive(self, dims) -> Primitive:
        raise NotImplementedError


class CuboidShape(Shape):
    name, fields = "cuboid", ("side_lengths",)

    def polyhedron(self, dims):
        return geometry.cuboid(dims)

    def mass_properties(self, dims):
        return geometry.cuboid_mass_properties(dims)

    def primitive(self, dims):
        return Box(tuple(dims))


class CylinderShape(Shape):
    """Its contact polyhedron is the inscribed square prism (docs/design.md §Arrangements and
    contacts); it is drawn and simulated as the true cylinder."""

    name, fields = "cylinder", ("radius", "height")

    def polyhedron(self, dims):
        return geometry.cylinder(*dims)

    def mass_properties(self, dims):
        return geometry.cylinder_mass_properties(*dims)

    def primitive(self, dims):
        return Cylinder(*dims)


class WedgeShape(Shape):
    """A right triangular prism in the bounding box ``side_lengths``, slope rising toward −x."""

    name, fields = "wedge", ("side_lengths",)

    def polyhedron(self, dims):
        return geometry.wedge(dims)

    def mass_properties(self, dims):
        return geometry.wedge_mass_properties(dims)

    def primitive(self, dims):
        return Mesh.hull(geometry.wedge(dims).vertices)


#: Every shape by name.
SHAPES: dict[str, Shape] = {s.name: s for s in (CuboidShape(), CylinderShape(), WedgeShape())}
SHAPE_NAMES: tuple[str, ...] = tuple(SHAPES)
#: Every field some shape takes.
SHAPE_FIELDS: tuple[str, ...] = tuple(dict.fromkeys(f for s in SHAPES.values() for f in s.fields))
