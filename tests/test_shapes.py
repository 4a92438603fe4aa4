"""The shape registry: every shape's fields, primitive and mass properties agree with each
other and with the analytic values."""

import numpy as np
import pytest

from upright_cli.shapes import SHAPE_FIELDS, SHAPES, Box, Cylinder, Mesh


def _mesh_volume_and_centroid(m: Mesh):
    """Volume [m³] and centroid (3,) [m] of a closed outward-wound mesh (signed tetrahedra)."""
    v = m.vertices[m.triangles]  # (T, 3, 3)
    vol = np.einsum("ti,ti->t", v[:, 0], np.cross(v[:, 1], v[:, 2])) / 6
    return vol.sum(), (vol[:, None] * v.sum(axis=1) / 4).sum(axis=0) / vol.sum()


def test_the_wedge_mesh_is_closed_outward_and_matches_its_mass_properties():
    dims = (0.3, 0.2, 0.1)
    wedge = SHAPES["wedge"]
    m = wedge.primitive(dims)
    assert isinstance(m, Mesh) and len(m.triangles) == 8  # two triangles, three rectangles of two
    vol, centroid = _mesh_volume_and_centroid(m)
    assert vol == pytest.approx(0.3 * 0.2 * 0.1 / 2)  # positive: every face wound outward
    np.testing.assert_allclose(centroid, wedge.mass_properties(dims).centroid, atol=1e-12)  # (-lx/6, 0, -lz/6)
    np.testing.assert_allclose(np.sort(m.vertices, axis=0), np.sort(wedge.polyhedron(dims).vertices, axis=0))
    centre = m.vertices.mean(axis=0)
    faces = m.vertices[m.triangles].mean(axis=1)
    assert (np.einsum("ij,ij->i", m.face_normals(), faces - centre) > 0).all()


def test_primitives_and_polyhedra_of_the_round_and_square_shapes():
    box = SHAPES["cuboid"].primitive((0.1, 0.2, 0.3))
    assert isinstance(box, Box) and box.size == (0.1, 0.2, 0.3)
    np.testing.assert_allclose(np.ptp(SHAPES["cuboid"].polyhedron((0.1, 0.2, 0.3)).vertices, axis=0), [0.1, 0.2, 0.3])
    cyl = SHAPES["cylinder"].primitive((0.05, 0.2))
    assert isinstance(cyl, Cylinder) and (cyl.radius, cyl.height) == (0.05, 0.2)
    # the contact polyhedron is the inscribed square prism: corners on the circle
    v = SHAPES["cylinder"].polyhedron((0.05, 0.2)).vertices
    np.testing.assert_allclose(np.hypot(v[:, 0], v[:, 1]), 0.05)
    I = SHAPES["cylinder"].mass_properties((0.05, 0.2)).inertia_unit
    np.testing.assert_allclose(np.diag(I), [(3 * 0.05**2 + 0.2**2) / 12] * 2 + [0.05**2 / 2])


def test_every_shape_names_its_fields():
    assert set(SHAPE_FIELDS) == {"side_lengths", "radius", "height"}
    for name, shape in SHAPES.items():
        assert shape.name == name and set(shape.fields) <= set(SHAPE_FIELDS)
