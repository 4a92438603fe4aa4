"""Shapes, mass properties (checked by independent integration) and contact detection."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

from upright_cli import geometry


def polyhedron_inertia_by_tetrahedra(vertices: np.ndarray):
    """Centroid and per-unit-mass inertia of the convex hull of ``vertices``, independently of
    the shape formulas: split the hull into Delaunay tetrahedra and sum their exact second
    moments ∫ x xᵀ dV = V/20 (Σ v_i v_iᵀ + s sᵀ), s = Σ v_i."""
    tets = vertices[Delaunay(vertices).simplices]  # (T, 4, 3)
    vol = np.abs(np.linalg.det(tets[:, 1:] - tets[:, :1])) / 6
    V = vol.sum()
    first = (vol[:, None] * tets.mean(axis=1)).sum(axis=0)
    s = tets.sum(axis=1)
    second = (vol[:, None, None] / 20 * (np.einsum("tvi,tvj->tij", tets, tets) + np.einsum("ti,tj->tij", s, s))).sum(0)
    c = first / V
    cov = second / V - np.outer(c, c)
    return c, np.trace(cov) * np.eye(3) - cov


def test_cuboid_inertia_matches_tetrahedral_integration():
    dims = (0.06, 0.09, 0.2)
    mp = geometry.cuboid_mass_properties(dims)
    c, I = polyhedron_inertia_by_tetrahedra(geometry.cuboid(dims).vertices)
    np.testing.assert_allclose(c, 0, atol=1e-12)
    np.testing.assert_allclose(mp.inertia_unit, I, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("dims", [(0.15, 0.15, 0.0401924), (0.1, 0.05, 0.08), (0.3, 0.02, 0.01)])
def test_wedge_mass_properties_match_tetrahedral_integration(dims):
    mp = geometry.wedge_mass_properties(dims)
    c, I = polyhedron_inertia_by_tetrahedra(geometry.wedge(dims).vertices)
    np.testing.assert_allclose(mp.centroid, c, atol=1e-12)
    np.testing.assert_allclose(mp.inertia_unit, I, rtol=1e-10, atol=1e-14)
    assert abs(I[0, 2]) > 1e-6  # the product of inertia is really there


def test_cylinder_inertia_matches_quadrature():
    """Gauss–Legendre in ρ and z and the periodic trapezoid rule in φ integrate the moments
    (polynomials in ρ, z and trigonometric polynomials in φ) exactly."""
    r, h = 0.035, 0.255
    x, w = np.polynomial.legendre.leggauss(8)
    rho, wr = (x + 1) * r / 2, w * r / 2
    phi = np.arange(16) * 2 * np.pi / 16
    wp = np.full(16, 2 * np.pi / 16)
    z, wz = x * h / 2, w * h / 2
    R, P, Z = np.meshgrid(rho, phi, z, indexing="ij")
    W = np.einsum("i,j,k->ijk", wr, wp, wz) * R  # Jacobian ρ
    X, Y = R * np.cos(P), R * np.sin(P)
    V = W.sum()
    ixx = (W * (Y**2 + Z**2)).sum() / V
    izz = (W * (X**2 + Y**2)).sum() / V
    np.testing.assert_allclose(V, np.pi * r**2 * h, rtol=1e-12)
    np.testing.assert_allclose(np.diag(geometry.cylinder_mass_properties(r, h).inertia_unit), [ixx, ixx, izz], rtol=1e-10)


def test_wedge_geometry_slope_and_faces():
    lx, ly, lz = 0.15, 0.15, 0.0401924
    W = geometry.wedge((lx, ly, lz))
    assert len(W.vertices) == 6
    # the sloped face's outward normal is (sin θ, 0, cos θ) with θ = atan(lz/lx) = 15°
    theta = np.arctan2(lz, lx)
    assert np.any(np.all(np.isclose(W.face_normals, [np.sin(theta), 0, np.cos(theta)]), axis=1))
    N, b = W.halfspaces()
    assert np.all(W.vertices @ N.T <= b + 1e-12)
    # top edge at x = -lx/2, z = +lz/2
    top = W.vertices[W.vertices[:, 2] > 0]
    np.testing.assert_allclose(top[:, 0], -lx / 2)


def test_every_face_normal_is_outward_and_supported():
    for poly in (geometry.cuboid((0.1, 0.2, 0.3)), geometry.cylinder(0.05, 0.1), geometry.wedge((0.1, 0.1, 0.05))):
        N, b = poly.halfspaces()
        on_face = np.abs(poly.vertices @ N.T - b) < 1e-12  # (n, f)
        assert np.all(on_face.sum(axis=0) >= 3)  # each normal belongs to a real face
        assert np.all(poly.vertices @ N.T <= b + 1e-12)


def test_clip_overlapping_squares():
    a = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    b = a + 1
    out = geometry.clip_convex(b, a)
    hull = geometry._hull2d(out)
    assert {tuple(p) for p in np.round(hull, 12)} == {(1, 1), (2, 1), (2, 2), (1, 2)}


def test_contact_patch_of_separated_and_penetrating_bodies():
    A = geometry.cuboid((0.1, 0.1, 0.1))
    B_apart = A.transformed(np.eye(3), np.array([0, 0, 0.103]))
    sep, patch = geometry.contact_patch(A, B_apart)
    assert patch is None and sep == pytest.approx(0.003)
    B_in = A.transformed(np.eye(3), np.array([0, 0, 0.098]))
    sep, patch = geometry.contact_patch(A, B_in)
    assert patch is None and sep == pytest.approx(-0.002)


def test_rest_height_on_slope():
    """A cube (side a, centred at x = 0) lowered onto a 45° slope z = -x first touches it with
    its (-x, -z) edge, where the slope is highest under it: h - a/2 = a/2, so h = a."""
    W = geometry.wedge((0.2, 0.2, 0.2))  # slope through (0.1, -0.1) and (-0.1, 0.1): z = -x
    a = 0.02
    cube = geometry.cuboid((a, a, a))
    assert geometry.rest_height(W, cube, np.array([0, 0, 1.0])) == pytest.approx(a, abs=1e-9)
    # not above the wedge at all: no resting height
    assert geometry.rest_height(W, cube.transformed(np.eye(3), np.array([1.0, 0, 0])), np.array([0, 0, 1.0])) is None
