"""Placing objects and locating their contacts; expected values derived by hand."""

from pathlib import Path

import numpy as np
import pytest

from upright_cli.arrangement import load_arrangement, parse_arrangement
from upright_cli.errors import ArrangementError

ARR = Path(__file__).resolve().parent.parent / "arrangements"
SHIPPED = ["bottle", "arch", "cups", "dice", "box", "wedge"]


def as_set(points, digits=9):
    return {tuple(np.round(p, digits) + 0.0) for p in points}


def contact(arr, first, second):
    return next(c for c in arr.contacts if c.pair == (first, second))


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_arrangements_load(name):
    arr = load_arrangement(ARR / f"{name}.yaml")
    assert arr.name == name and arr.contacts
    assert "Source:" in arr.text  # each names its source experiment


def test_box_on_tray():
    arr = parse_arrangement("""
objects:
  - {name: box, shape: cuboid, side_lengths: [0.06, 0.08, 0.2], mass: 0.5, parent: tray, offset: [0.01, -0.02]}
contacts:
  - {between: [tray, box], mu: 0.2, mu_margin: 0.02}
""")
    c = contact(arr, "tray", "box")
    expected = {(0.01 + sx * 0.03, -0.02 + sy * 0.04, 0.0) for sx in (-1, 1) for sy in (-1, 1)}
    assert as_set(c.points) == as_set(expected)
    np.testing.assert_allclose(c.normal, [0, 0, 1])
    np.testing.assert_allclose(np.cross(c.t1, c.t2), c.normal, atol=1e-12)
    assert (c.mu, c.mu - c.mu_margin) == (0.2, pytest.approx(0.18))
    np.testing.assert_allclose(arr.body("box").com_e, [0.01, -0.02, 0.1])


def test_cylinder_beside_box():
    """A cylinder (r 0.03) whose +x corner of its square patch touches a box's -x face: a
    vertical line contact from the tray up to the shorter body's height, normal -x."""
    arr = parse_arrangement("""
objects:
  - {name: cyl, shape: cylinder, radius: 0.03, height: 0.1, mass: 0.1, parent: tray, offset: [-0.03, 0]}
  - {name: box, shape: cuboid, side_lengths: [0.06, 0.06, 0.06], mass: 0.1, parent: tray, offset: [0.03, 0]}
contacts:
  - {between: [tray, cyl], mu: 0.3}
  - {between: [tray, box], mu: 0.4}
  - {between: [box, cyl], mu: 0.5}
""")
    tray_cyl = contact(arr, "tray", "cyl")
    assert as_set(tray_cyl.points) == as_set([(-0.06, 0, 0), (0, 0, 0), (-0.03, -0.03, 0), (-0.03, 0.03, 0)])
    side = contact(arr, "box", "cyl")
    np.testing.assert_allclose(side.normal, [-1, 0, 0], atol=1e-12)
    assert as_set(side.points) == as_set([(0, 0, 0), (0, 0, 0.06)])
    assert side.mu == 0.5


def test_arch_top_block_has_two_supports():
    arr = load_arrangement(ARR / "arch.yaml")
    np.testing.assert_allclose(arr.body("top").com_e, [0.0515, 0, 0.103 + 0.019])
    on1, on2 = contact(arr, "block1", "top"), contact(arr, "block2", "top")
    assert as_set(on1.points) == as_set([(x, y, 0.103) for x in (0, 0.038) for y in (-0.045, 0.045)])
    assert as_set(on2.points) == as_set([(x, y, 0.103) for x in (0.065, 0.103) for y in (-0.045, 0.045)])
    for c in (on1, on2):
        np.testing.assert_allclose(c.normal, [0, 0, 1])
        assert c.mu == 0.42 and c.mu - c.mu_margin == pytest.approx(0.378)


def test_box_lying_on_wedge_slope():
    """Block (l, w, h) rotated by the slope angle θ about y and lowered onto the wedge with its
    centre at x = 0. Its bottom-face centre b = c - (h/2) n lies on the slope plane
    n·(p - (lx/2, 0, -lz/2)) = 0 with n = (sin θ, 0, cos θ); the corners are
    b ± (l/2) s ± (w/2) y with s = (cos θ, 0, -sin θ) the downhill direction."""
    arr = load_arrangement(ARR / "wedge.yaml")
    lx, lz = 0.15, 0.0401924
    l, w, h = 0.103, 0.09, 0.038
    theta = np.arctan2(lz, lx)
    n = np.array([np.sin(theta), 0, np.cos(theta)])
    s = np.array([np.cos(theta), 0, -np.sin(theta)])
    wedge_bottom = 0.0  # on the tray
    p0 = np.array([lx / 2, 0, wedge_bottom])  # low end of the slope
    # c = (0, 0, zc); n·(c - h/2 n - p0) = 0  ->  zc = (h/2 + n·p0) / n_z
    zc = (h / 2 + n @ p0) / n[2]
    b = np.array([0, 0, zc]) - h / 2 * n
    expected = [b + sl * l / 2 * s + sw * w / 2 * np.array([0, 1, 0]) for sl in (-1, 1) for sw in (-1, 1)]
    c = contact(arr, "wedge", "block")
    np.testing.assert_allclose(c.normal, n, atol=1e-6)
    assert as_set(c.points, 5) == as_set(expected, 5)
    np.testing.assert_allclose(arr.body("block").com_e, [0, 0, zc], atol=1e-6)
    assert contact(arr, "tray", "wedge").mu == 0.3


def test_stacked_dice():
    arr = load_arrangement(ARR / "dice.yaml")
    a = 0.065
    c = contact(arr, "die1", "die2")
    assert as_set(c.points) == as_set([(0.0325 + sx * a / 2, sy * a / 2, a) for sx in (-1, 1) for sy in (-1, 1)])
    np.testing.assert_allclose(c.normal, [0, 0, 1])
    np.testing.assert_allclose(arr.body("die2").com_e, [0.0325, 0, 1.5 * a])
    assert c.mu == 0.71 and c.mu - c.mu_margin == pytest.approx(0.639)


@pytest.mark.parametrize("name", SHIPPED)
def test_inset_moves_points_exactly_the_inset_toward_the_patch_centre(name):
    arr = load_arrangement(ARR / f"{name}.yaml")
    for c in arr.contacts:
        moved = c.points_inset - c.points
        np.testing.assert_allclose(np.linalg.norm(moved, axis=1), c.inset, atol=1e-12)
        np.testing.assert_allclose(moved @ c.normal, 0, atol=1e-12)  # stays in the contact plane
        if c.inset:
            centre = c.points.mean(axis=0)  # the patches here are parallelograms or squares
            before = np.linalg.norm(c.points - centre, axis=1)
            after = np.linalg.norm(c.points_inset - centre, axis=1)
            np.testing.assert_allclose(before - after, c.inset, atol=1e-12)


def test_bottle_inset_corner_positions():
    """The bottle's square patch has corners at radius r = 0.035 on the ±x, ±y axes about its
    centre (0.035, -0.035); an inset of 5 mm leaves them at radius 0.030."""
    c = load_arrangement(ARR / "bottle.yaml").contacts[0]
    centre = np.array([0.035, -0.035, 0])
    expected = [centre + 0.030 * np.array(d) for d in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))]
    assert as_set(c.points_inset) == as_set(expected)


def test_rotated_and_offset_child_is_placed_in_its_parent_frame():
    """A cube on a cube yawed by 90°: the child's offset (0.01, 0) in the parent's frame is
    (0, 0.01) in the tray frame."""
    q = [0.0, 0.0, float(np.sin(np.pi / 4)), float(np.cos(np.pi / 4))]
    arr = parse_arrangement(f"""
objects:
  - {{name: a, shape: cuboid, side_lengths: [0.1, 0.1, 0.1], mass: 1, parent: tray, orientation: {q}}}
  - {{name: b, shape: cuboid, side_lengths: [0.05, 0.05, 0.05], mass: 1, parent: a, offset: [0.01, 0]}}
contacts:
  - {{between: [tray, a], mu: 0.5}}
  - {{between: [a, b], mu: 0.5}}
""")
    np.testing.assert_allclose(arr.body("b").com_e, [0, 0.01, 0.125], atol=1e-12)


def test_wedge_inertia_rotates_into_tray_frame():
    arr = load_arrangement(ARR / "wedge.yaml")
    b = arr.body("block")
    I_o = np.diag([0.09**2 + 0.038**2, 0.103**2 + 0.038**2, 0.103**2 + 0.09**2]) * 0.18 / 12
    np.testing.assert_allclose(b.inertia_e, b.C_eo @ I_o @ b.C_eo.T, atol=1e-15)


BAD = {
    "unknown key": ("objects:\n  - {name: a, shape: cuboid, side_lengths: [1,1,1], mass: 1, parent: tray, colour: red}\n",
                    "object 'a'", "colour"),
    "missing field": ("objects:\n  - {name: a, shape: cuboid, side_lengths: [1,1,1], parent: tray}\n", "object 'a'", "mass"),
    "non-positive mass": ("objects:\n  - {name: a, shape: cuboid, side_lengths: [1,1,1], mass: 0, parent: tray}\n",
                          "object 'a'", "mass"),
    "unknown parent": ("objects:\n  - {name: a, shape: cuboid, side_lengths: [1,1,1], mass: 1, parent: ghost}\n",
                       "object 'a'", "parent"),
    "parent cycle": ("objects:\n  - {name: a, shape: cuboid, side_lengths: [1,1,1], mass: 1, parent: b}\n"
                     "  - {name: b, shape: cuboid, side_lengths: [1,1,1], mass: 1, parent: a}\n", "object ", "parent"),
    "penetrating objects": (
        "objects:\n  - {name: a, shape: cuboid, side_lengths: [0.1,0.1,0.1], mass: 1, parent: tray}\n"
        "  - {name: b, shape: cuboid, side_lengths: [0.1,0.1,0.1], mass: 1, parent: tray, offset: [0.05, 0]}\n"
        "contacts:\n  - {between: [tray, a], mu: 0.5}\n  - {between: [tray, b], mu: 0.5}\n", "object 'b'", "offset"),
    "object not touching its parent": (
        "objects:\n  - {name: a, shape: cuboid, side_lengths: [0.1,0.1,0.1], mass: 1, parent: tray, offset: [0.5, 0]}\n"
        "contacts:\n  - {between: [tray, a], mu: 0.5}\n", "object 'a'", "offset"),
    "contact between objects that do not touch": (
        "objects:\n  - {name: a, shape: cuboid, side_lengths: [0.05,0.05,0.05], mass: 1, parent: tray, offset: [-0.1, 0]}\n"
        "  - {name: b, shape: cuboid, side_lengths: [0.05,0.05,0.05], mass: 1, parent: tray, offset: [0.1, 0]}\n"
        "contacts:\n  - {between: [tray, a], mu: 0.5}\n  - {between: [tray, b], mu: 0.5}\n"
        "  - {between: [a, b], mu: 0.5}\n", "contact [a, b]", "between"),
    "negative mu": ("objects:\n  - {name: a, shape: cuboid, side_lengths: [0.1,0.1,0.1], mass: 1, parent: tray}\n"
                    "contacts:\n  - {between: [tray, a], mu: -0.1}\n", "contact [tray, a]", "mu"),
    "inset larger than the support": (
        "objects:\n  - {name: a, shape: cuboid, side_lengths: [0.02,0.02,0.1], mass: 1, parent: tray}\n"
        "contacts:\n  - {between: [tray, a], mu: 0.5, support_inset: 0.02}\n", "contact [tray, a]", "support_inset"),
    "missing contact with the parent": (
        "objects:\n  - {name: a, shape: cuboid, side_lengths: [0.1,0.1,0.1], mass: 1, parent: tray}\n", "object 'a'", "parent"),
    "shape field of another shape": (
        "objects:\n  - {name: a, shape: cuboid, side_lengths: [1,1,1], radius: 1, mass: 1, parent: tray}\n",
        "object 'a'", "radius"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_names_file_item_and_field(case):
    text, item, field = BAD[case]
    with pytest.raises(ArrangementError) as info:
        parse_arrangement(text, source="bad.yaml")
    err = info.value
    assert err.source == "bad.yaml" and err.field == field and item in err.item
    assert "\n" not in str(err)


# ---- loading is linear in the number of objects --------------------------------------------------

def _columns(n: int, cols: int = 5) -> str:
    """n boxes in a cols x cols grid of columns on the tray, each on the one below."""
    objects, contacts = ["objects:"], ["contacts:"]
    for i in range(n):
        c, level = i % (cols * cols), i // (cols * cols)
        parent = "tray" if level == 0 else f"b{i - cols * cols}"
        offset = f"[{(c % cols - 2) * 0.05:.3f}, {(c // cols - 2) * 0.05:.3f}]" if level == 0 else "[0, 0]"
        objects.append(f"  - {{name: b{i}, shape: cuboid, side_lengths: [0.04, 0.04, 0.01], mass: 0.01, "
                       f"parent: {parent}, offset: {offset}}}")
        contacts.append(f"  - {{between: [{parent}, b{i}], mu: 0.5}}")
    return "\n".join(objects + contacts) + "\n"


def _work(monkeypatch, text: str) -> tuple[int, int]:
    """(bodies the penetration check's broad phase examined, exact separation tests) to load ``text``."""
    import upright_cli.arrangement as arrangement
    from upright_cli import geometry

    made, exact = [], []

    class Recorded(arrangement._Overlaps):
        def __init__(self, cell):
            super().__init__(cell)
            made.append(self)

    separation = geometry.separation

    def counted(a, b):
        exact.append(1)
        return separation(a, b)

    monkeypatch.setattr(arrangement, "_Overlaps", Recorded)
    monkeypatch.setattr(geometry, "separation", counted)
    parse_arrangement(text)
    return made[0].examined, len(exact)


def test_placing_objects_is_linear_in_their_number(monkeypatch):
    """Each object was tested against every one placed before it (n(n+1)/2 separations: 20,100
    for 200 objects, 320,400 for 800, 52 s of `upright inspect`); the broad phase examines only
    bodies near it, so the work per object does not grow with n."""
    small, large = _work(monkeypatch, _columns(200)), _work(monkeypatch, _columns(800))
    assert large[0] / 800 <= 2 * small[0] / 200 and large[1] / 800 <= 2 * small[1] / 200
    assert large[0] < 800 * 30 and large[1] < 800 * 5  # against 320,400 pairs before
    # the result is unchanged: a penetration found by the broad phase is still reported
    bad = _columns(30).replace("name: b29, shape: cuboid, side_lengths: [0.04, 0.04, 0.01]",
                               "name: b29, shape: cuboid, side_lengths: [0.09, 0.04, 0.01]")
    with pytest.raises(ArrangementError, match=r"object 'b29': field 'offset': penetrates 'b28' by 10 mm"):
        parse_arrangement(bad)


@pytest.mark.slow  # 12 s: a thousand LPs to rest the objects
def test_a_tall_tower_listed_top_first_loads():
    """Placement order was found recursively, parent by parent: 1050 objects one on another,
    listed from the top, passed Python's recursion limit."""
    text = _columns(1050, cols=1).replace("[-0.100, -0.100]", "[0, 0]")
    head, contacts = text.split("contacts:\n")
    lines = head.splitlines()
    arr = parse_arrangement("\n".join([lines[0], *reversed(lines[1:])]) + "\ncontacts:\n" + contacts)
    assert arr.bodies[0].name == "b0" and arr.body("b1049").r_oe_e[2] == pytest.approx(0.005 + 1049 * 0.01, abs=1e-9)
