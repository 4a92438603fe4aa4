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


@pytest.mark.parametrize("cone", ["pyramid", "exact"])
@pytest.mark.parametrize("low,high", [(10, 20), (5, 20), (15, 20), (10, 30), (20, 30), (2, 8), (14, 28), (6, 12), (3, 6)])
def test_two_wedges_share_one_tilt(low, high, cone):
    """Wedges of slopes a < b side by side share the tray's pitch -φ. The tray contacts need
    tan φ, the boxes tan|a - φ| and tan|b - φ|; the largest is smallest at φ = b/2, giving
    mu_min = tan(b/2). Capped in file order, the tray pairs and the steep box then hold φ at
    b/2, so the shallow box needs only tan|a - b/2| (nothing at all for a = b/2, where its
    slope is level). Each value is at most MU_MARGIN plus round-off above the analytic one,
    never below it (a coefficient under the minimum would let robust mode plan with too
    little). The bisection of yes/no feasibility answers left the shallow box up to 0.18 too
    high on one CPU (0.083 for the 10° box, which needs 0) while passing on another."""
    from upright_cli.friction import MU_MARGIN

    o1, c1 = wedge_with_box(float(low), y=-0.07, name="w1", block="b1")
    o2, c2 = wedge_with_box(float(high), y=0.07, name="w2", block="b2")
    r = minimum_friction(parse_arrangement(f"objects:{o1}{o2}contacts:{c1}{c2}"), cone)
    half = math.tan(math.radians(high / 2))
    exact = np.array([half, math.tan(math.radians(abs(low - high / 2))), half, half])
    err = np.asarray(r.mu_per_contact) - exact
    assert err.min() >= -1e-8 and err.max() <= MU_MARGIN + 1e-8, err
    assert r.mu_min == pytest.approx(half, abs=MU_MARGIN + 1e-8)
    assert math.degrees(r.pitch) == pytest.approx(-high / 2, abs=1e-4)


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


# ---- normal forces ≥ 0 and the level-tray verdict ---------------------------------------------

TRAY_HALF = 0.285 / 2  # the tray's half side [m] (arrangement.TRAY_SIDE_LENGTHS)


def box_at(x: float, a: float = 0.06, h: float = 0.2, orientation=(0, 0, 0, 1)):
    """A box of side a and height h at offset x along the tray's x axis (mu 0.5)."""
    return parse_arrangement(f"""
objects:
  - {{name: box, shape: cuboid, side_lengths: [{a}, {a}, {h}], mass: 0.5, parent: tray, offset: [{x}, 0],
     orientation: {list(orientation)}}}
contacts:
  - {{between: [tray, box], mu: 0.5}}
""")


@pytest.mark.parametrize("cone", ["pyramid", "exact"])
def test_overhanging_com_cannot_rest_on_a_level_tray(cone):
    """Box centred at x = 0.16, beyond the tray's edge at 0.1425: its support is the strip
    [0.13, 0.1425] and its CoM lies outside it, so no pushing forces hold it on a level tray at
    any mu. (It was reported balanced at mu = 0, by negative normal forces.) Only tilted by
    φ, tan φ = (0.16 - 0.1425) / 0.1, is its CoM over the edge, which then needs mu ≥ tan φ."""
    r = minimum_friction(box_at(0.16), cone)
    assert not r.balanceable and r.level.tipping == ("box",)
    assert "'box' would tip over" in r.level.reason
    assert r.mu_min == pytest.approx((0.16 - TRAY_HALF) / 0.1, abs=1e-7)
    assert math.tan(-r.pitch) == pytest.approx((0.16 - TRAY_HALF) / 0.1, abs=1e-6)


def test_com_just_inside_the_support_needs_no_friction():
    """Centred at x = 0.14, its CoM 2.5 mm inside the tray's edge (the support's outer side)."""
    r = minimum_friction(box_at(0.14))
    assert r.balanceable and r.level.reason == ""
    assert r.mu_min == 0.0 and abs(r.pitch) < 1e-9


def test_box_tilted_onto_one_edge_cannot_rest_on_a_level_tray():
    """Rotated 15° about y, the box stands on one bottom edge at x_e = (a/2) cos 15° - (h/2) sin 15°
    = 3.1 mm with its CoM at height z_c = (a/2) sin 15° + (h/2) cos 15° above x = 0: on a level
    tray it tips. Only a tray tilted by atan(x_e / z_c) puts the CoM over the edge."""
    th = math.radians(15)
    r = minimum_friction(box_at(0.0, orientation=(0, math.sin(th / 2), 0, math.cos(th / 2))))
    x_e, z_c = 0.03 * math.cos(th) - 0.1 * math.sin(th), 0.03 * math.sin(th) + 0.1 * math.cos(th)
    assert not r.balanceable and r.level.tipping == ("box",)
    assert r.mu_min == pytest.approx(x_e / z_c, abs=1e-7)


#: minimum_friction's values for the shipped arrangements before normal forces were kept ≥ 0
#: (their supports hold them, so the fix must leave them exactly as they were).
SHIPPED_MU_MIN = {("wedge", "pyramid"): (0.13165255449712276, 0.13165255449712276),
                  ("wedge", "exact"): (0.1316525461152196, 0.1316525461152196)}


@pytest.mark.parametrize("cone", ["pyramid", "exact"])
@pytest.mark.parametrize("name", ["bottle", "arch", "cups", "dice", "box", "wedge", "stack3"])
def test_shipped_arrangements_are_balanceable_and_unchanged(name, cone):
    from upright_cli.arrangement import resolve_arrangement

    r = minimum_friction(load_arrangement(resolve_arrangement(name)), cone)
    assert r.balanceable
    expected = SHIPPED_MU_MIN.get((name, cone), (0.0,) * len(r.mu_per_contact))
    # to the solver's feasibility tolerance, not its last bits (those move with clarabel's
    # version and the BLAS); a change of formulation moves them by far more
    np.testing.assert_allclose(r.mu_per_contact, expected, rtol=1e-6, atol=1e-9)


def test_cli_says_plainly_when_an_arrangement_cannot_be_balanced(tmp_path):
    import json

    from click.testing import CliRunner

    from upright_cli.cli import main

    path = tmp_path / "over.yaml"
    path.write_text("objects:\n  - {name: box, shape: cuboid, side_lengths: [0.06, 0.06, 0.2], mass: 0.5, parent: tray, "
                    "offset: [0.16, 0]}\ncontacts:\n  - {between: [tray, box], mu: 0.5}\n")
    runner = CliRunner()
    for cmd in ("inspect", "min-friction"):
        out = json.loads(runner.invoke(main, [cmd, str(path), "--json"]).output)
        assert out["balanceable"] is False and "'box' would tip over" in out["reason"]
        text = runner.invoke(main, [cmd, str(path)]).output
        assert ("balanceable at rest on a level tray: NO" if cmd == "inspect" else "NOT balanceable on a level tray") in text
    shipped = json.loads(runner.invoke(main, ["inspect", str(ARR / "box.yaml"), "--json"]).output)
    assert shipped["balanceable"] is True and shipped["reason"] is None
