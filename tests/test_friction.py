"""Minimum statically-feasible friction against analytic values."""

import math
from pathlib import Path

import numpy as np
import pytest

from upright_cli.arrangement import load_arrangement, parse_arrangement
from upright_cli.friction import minimum_friction

ARR = Path(__file__).resolve().parent.parent / "arrangements"


@pytest.mark.parametrize("cone", ["pyramid", "exact"])
@pytest.mark.parametrize("name", ["bottle", "arch", "cups", "dice", "box"])
def test_parallel_supports_need_no_friction(name, cone):
    r = minimum_friction(load_arrangement(ARR / f"{name}.yaml"), cone)
    assert r.mu_min == 0.0 and all(m == 0.0 for m in r.mu_per_contact)
    assert abs(r.roll) < 1e-9 and abs(r.pitch) < 1e-9
    assert r.feasible_with_measured_mu


def wedge_with_box(theta_deg, mu=0.5, yaw_deg=0.0, y=0.0, name="w", block="b"):
    """A wedge 0.1 long with slope θ (rising toward -x) and a small box rotated to lie flat on it."""
    th = math.radians(theta_deg)
    lz = 0.1 * math.tan(th)
    qy = [0, math.sin(th / 2), 0, math.cos(th / 2)]
    qz = [0, 0, math.sin(math.radians(yaw_deg) / 2), math.cos(math.radians(yaw_deg) / 2)]
    return f"""
  - {{name: {name}, shape: wedge, side_lengths: [0.1, 0.1, {lz!r}], mass: 0.1, parent: tray, offset: [0, {y}], orientation: {qz}}}
  - {{name: {block}, shape: cuboid, side_lengths: [0.04, 0.04, 0.02], mass: 0.2, parent: {name}, orientation: {qy}}}
""", f"""
  - {{between: [tray, {name}], mu: {mu}}}
  - {{between: [{name}, {block}], mu: {mu}}}
"""


@pytest.mark.parametrize("cone", ["pyramid", "exact"])
@pytest.mark.parametrize("theta", [5.0, 10.0, 15.0, 25.0])
def test_box_on_wedge_matches_analytic_minimum(theta, cone):
    """Tilt the tray by φ toward the slope's low side (pitch -φ). The tray holds the whole
    stack, whose weight then makes angle φ with the tray normal: it needs mu ≥ tan φ. The box
    sees the slope at θ - φ: it needs mu ≥ tan(θ - φ). The larger of the two is smallest at
    φ = θ/2, so mu_min = tan(θ/2) for both pairs, at pitch -θ/2 and roll 0. The tangential
    forces lie along each contact's t1 (the x axis projected on the contact plane), so the
    inner pyramid loses nothing and both cone types give the same value."""
    objects, contacts = wedge_with_box(theta)
    r = minimum_friction(parse_arrangement(f"objects:{objects}contacts:{contacts}"), cone)
    expected = math.tan(math.radians(theta / 2))
    assert r.mu_min == pytest.approx(expected, abs=1e-7)
    np.testing.assert_allclose(r.mu_per_contact, [expected, expected], atol=1e-7)
    assert math.degrees(r.pitch) == pytest.approx(-theta / 2, abs=1e-4)
    assert math.degrees(r.roll) == pytest.approx(0.0, abs=1e-4)


def test_measured_mu_below_the_minimum_is_reported_infeasible():
    objects, contacts = wedge_with_box(15.0, mu=0.12)  # tan 7.5° = 0.1317 > 0.12
    r = minimum_friction(parse_arrangement(f"objects:{objects}contacts:{contacts}"))
    assert not r.feasible_with_measured_mu
    objects, contacts = wedge_with_box(15.0, mu=0.14)
    assert minimum_friction(parse_arrangement(f"objects:{objects}contacts:{contacts}")).feasible_with_measured_mu


def test_two_wedges_share_one_tilt():
    """Wedges of 10° and 20° side by side share the tray's pitch -φ. Tray contacts need tan φ,
    the boxes tan(10° - φ) and tan(20° - φ); the largest is smallest at φ = 10°, giving
    mu_min = tan 10° — and there the 10° box needs no friction at all (its slope is level)."""
    o1, c1 = wedge_with_box(10.0, y=-0.07, name="w1", block="b1")
    o2, c2 = wedge_with_box(20.0, y=0.07, name="w2", block="b2")
    r = minimum_friction(parse_arrangement(f"objects:{o1}{o2}contacts:{c1}{c2}"))
    t10 = math.tan(math.radians(10))
    np.testing.assert_allclose(r.mu_per_contact, [t10, 0.0, t10, t10], atol=1e-7)
    assert math.degrees(r.pitch) == pytest.approx(-10.0, abs=1e-4)


def test_exact_cone_never_needs_more_than_the_pyramid():
    """Yawed 30°, the slope's tangential force is off the pyramid's axes, where the inner
    pyramid is strictly smaller than the circular cone."""
    objects, contacts = wedge_with_box(15.0, yaw_deg=30.0)
    arr = parse_arrangement(f"objects:{objects}contacts:{contacts}")
    pyr, exact = minimum_friction(arr, "pyramid"), minimum_friction(arr, "exact")
    assert exact.mu_min == pytest.approx(math.tan(math.radians(7.5)), abs=1e-7)  # cones are isotropic
    assert pyr.mu_min > exact.mu_min + 1e-3


def test_shipped_wedge():
    r = minimum_friction(load_arrangement(ARR / "wedge.yaml"))
    assert r.mu_min == pytest.approx(math.tan(math.radians(7.5)), abs=1e-6)
    assert r.feasible_with_measured_mu
