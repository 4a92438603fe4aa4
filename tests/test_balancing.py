"""Balancing constraints: static feasibility with physical thresholds, finite-difference Jacobians."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from upright_cli.arrangement import load_arrangement, parse_arrangement
from upright_cli.balancing import KinematicState, balancing_constraints
from upright_cli.vocabulary import MODES
from upright_cli.errors import UprightError

ARR = Path(__file__).resolve().parent.parent / "arrangements"
SHIPPED = ["bottle", "arch", "cups", "dice", "box", "wedge", "stack3"]
G = 9.81


@pytest.fixture(scope="module")
def arrangements():
    return {n: load_arrangement(ARR / f"{n}.yaml") for n in SHIPPED}


def Ry(deg):
    return Rotation.from_euler("y", deg, degrees=True).as_matrix()


def tall_box(mu=1.0, a=0.06, h=0.2):
    return parse_arrangement(f"""
objects:
  - {{name: box, shape: cuboid, side_lengths: [{a}, {a}, {h}], mass: 0.5, parent: tray}}
contacts:
  - {{between: [tray, box], mu: {mu}}}
""")


def assert_balanced(bc, kin, xi):
    """Residuals within the interior-point solver's tolerance, for forces of order 1 N."""
    assert np.max(np.abs(bc.equality(kin, xi))) < 1e-7
    assert np.min(bc.inequality(kin, xi), initial=0.0) > -1e-7


@pytest.mark.parametrize("mode", ["full", "robust"])
@pytest.mark.parametrize("name", SHIPPED)
def test_level_and_still_is_balanced(arrangements, name, mode):
    arr = arrangements[name]
    bc = balancing_constraints(arr, mode)
    if name == "wedge":  # needs friction: hold the tray at the tilt min-friction found
        from upright_cli.friction import minimum_friction

        r = minimum_friction(arr)
        kin = KinematicState.at_rest(Rotation.from_euler("YX", [r.pitch, r.roll]).as_matrix())
    else:
        kin = KinematicState.at_rest(np.eye(3))
    xi = bc.static_forces(kin)
    assert xi is not None
    assert_balanced(bc, kin, xi)
    # the normal forces carry the total weight: Σ f_z over tray contacts = g Σ m
    f = bc.layout.forces_e(xi)[0]
    on_tray = np.array([arr.contacts[c].first == "tray" for c in bc.layout.contact])
    total = (kin.C_we[0] @ f[on_tray].sum(axis=0))[2]
    assert total == pytest.approx(G * sum(b.mass for b in arr.balanced_bodies), rel=1e-8)


def test_tipping_angle():
    """A box of half-width a/2 with CoM at height h/2 tips when tan(tilt) > a/h (friction 1 so it
    cannot slide first). Check 0.3° either side of atan(a/h) = 16.70°."""
    bc = balancing_constraints(tall_box(mu=1.0), "full")
    tip = np.degrees(np.arctan(0.06 / 0.2))
    assert bc.static_forces(KinematicState.at_rest(Ry(tip - 0.3))) is not None
    assert bc.static_forces(KinematicState.at_rest(Ry(tip + 0.3))) is None


def test_sliding_angle_of_shipped_box(arrangements):
    """box.yaml in full mode plans with mu = 0.2 - 0.02 = 0.18; along a pyramid edge direction
    (pitch about y, tangential force along t1 = x) it slides at atan(0.18) = 10.20°, before its
    tipping angle atan((0.03 - 0.005/√2) / 0.1) = 14.8° with the inset."""
    bc = balancing_constraints(arrangements["box"], "full")
    slide = np.degrees(np.arctan(0.18))
    assert bc.static_forces(KinematicState.at_rest(Ry(slide - 0.2))) is not None
    assert bc.static_forces(KinematicState.at_rest(Ry(slide + 0.2))) is None
    robust = balancing_constraints(arrangements["box"], "robust")  # mu = 0: only level works
    assert robust.static_forces(KinematicState.at_rest(Ry(0.5))) is None


def test_tipping_of_shipped_bottle_with_inset(arrangements):
    """The bottle's patch corners sit 0.030 m from its axis after the inset, its CoM 0.1275 m up:
    with ample friction it tips at atan(0.030 / 0.1275) = 13.24° about y."""
    arr = arrangements["bottle"]
    bc = balancing_constraints(arr, "robust", mu_min=[2.0])
    tip = np.degrees(np.arctan(0.030 / 0.1275))
    assert bc.static_forces(KinematicState.at_rest(Ry(tip - 0.2))) is not None
    assert bc.static_forces(KinematicState.at_rest(Ry(tip + 0.2))) is None


def test_horizontal_acceleration_needs_friction(arrangements):
    """Level tray accelerating along x: the box needs |a_x| ≤ mu g (mu = 0.18 in full mode)."""
    bc = balancing_constraints(arrangements["box"], "full")

    def kin(ax):
        k = KinematicState.at_rest(np.eye(3))
        return k._replace(a_e=np.array([[ax, 0.0, 0.0]]))

    assert bc.static_forces(kin(0.95 * 0.18 * G)) is not None
    assert bc.static_forces(kin(1.05 * 0.18 * G)) is None


def test_vertical_acceleration_scales_normal_force(arrangements):
    bc = balancing_constraints(arrangements["bottle"], "robust")
    kin = KinematicState.at_rest(np.eye(3))._replace(a_e=np.array([[0, 0, 3.0]]))
    xi = bc.static_forces(kin)
    assert xi.sum() == pytest.approx(0.827 * (G + 3.0), rel=1e-9)  # scalar normal forces


def test_tilt_aligned_with_gravito_inertial_acceleration_needs_no_friction(arrangements):
    """Tilted by φ while accelerating at g tan φ toward the tilt, the gravito-inertial
    acceleration a - g is along the tray normal: frictionless (robust) forces balance the box,
    and the `aligned` residual is zero. Without the acceleration they do not."""
    arr = arrangements["box"]
    phi = 8.0
    C = Ry(phi)
    a_w = np.array([G * np.tan(np.radians(phi)), 0, 0])
    moving = KinematicState(C[None], np.zeros((1, 3)), np.zeros((1, 3)), (C.T @ a_w)[None])
    robust = balancing_constraints(arr, "robust")
    assert robust.static_forces(moving) is not None
    assert robust.static_forces(KinematicState.at_rest(C)) is None
    aligned = balancing_constraints(arr, "aligned")
    np.testing.assert_allclose(aligned.equality(moving), 0, atol=1e-12)
    assert aligned.inequality(moving)[0, 0] > 0


def test_upward_residual_is_tray_tilt(arrangements):
    bc = balancing_constraints(arrangements["bottle"], "upward")
    np.testing.assert_allclose(bc.equality(KinematicState.at_rest(np.eye(3))), 0)
    r = bc.equality(KinematicState.at_rest(Ry(10)))
    np.testing.assert_allclose(r, [[-np.sin(np.radians(10)), 0]], atol=1e-12)


def test_sizes_of_the_paper_problems(arrangements):
    """Robust bottle: 4 scalar forces; full cups: 28 points x 3 forces and 4 pyramid rows each."""
    rb = balancing_constraints(arrangements["bottle"], "robust")
    assert (rb.n_xi, rb.n_eq, rb.n_ineq) == (4, 6, 4)
    fc = balancing_constraints(arrangements["cups"], "full")
    assert (fc.n_xi, fc.n_eq, fc.n_ineq) == (84, 42, 112)
    assert balancing_constraints(arrangements["wedge"], "robust").n_xi == 24  # friction needed


def test_unknown_mode(arrangements):
    with pytest.raises(UprightError, match="unknown constraint mode"):
        balancing_constraints(arrangements["box"], "sideways")


# ---- finite-difference Jacobians -------------------------------------------------------------


def random_state(rng, n=4):
    C = Rotation.random(n, random_state=rng).as_matrix()
    return KinematicState(C, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 3)


def perturbed(kin, which, i, h):
    d = np.zeros(3)
    d[i] = h
    if which == "theta":
        return kin._replace(C_we=kin.C_we @ Rotation.from_rotvec(d).as_matrix())
    field = {"omega": "omega_e", "alpha": "alpha_e", "a": "a_e"}[which]
    return kin._replace(**{field: getattr(kin, field) + d})


def check_fd(f, J, kin, which, h=1e-6):
    fd = np.stack([(f(perturbed(kin, which, i, h)) - f(perturbed(kin, which, i, -h))) / (2 * h) for i in range(3)], -1)
    scale = max(np.abs(fd).max(initial=0.0), 1e-3)
    assert np.abs(J - fd).max(initial=0.0) <= 1e-6 * scale, which


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", ["bottle", "dice", "wedge", "arch"])
def test_jacobians_match_finite_differences(arrangements, name, mode):
    rng = np.random.default_rng(hash((name, mode)) % 2**32)
    bc = balancing_constraints(arrangements[name], mode)
    kin = random_state(rng)
    xi = rng.normal(size=(len(kin.C_we), bc.n_xi))
    Jeq, Jin = bc.equality_jacobians(kin), bc.inequality_jacobians(kin)
    for which in ("theta", "omega", "alpha", "a"):
        check_fd(lambda k: bc.equality(k, xi), getattr(Jeq, which), kin, which)
        check_fd(lambda k: bc.inequality(k, xi), getattr(Jin, which), kin, which)
    # force Jacobians (both are linear in xi: a finite difference is exact up to round-off)
    for f, J in ((bc.equality, bc.equality_force_jacobian()), (bc.inequality, bc.inequality_force_jacobian())):
        for j in range(bc.n_xi):
            e = np.zeros(bc.n_xi)
            e[j] = 1e-3
            fd = (f(kin, xi + e) - f(kin, xi - e)) / 2e-3
            np.testing.assert_allclose(fd, np.broadcast_to(J[:, j], fd.shape), atol=1e-9)
    if mode in ("full", "robust"):
        assert np.abs(Jeq.omega).max() > 0 and np.abs(Jeq.theta).max() > 0  # not vacuous


@pytest.mark.parametrize("name,mode", [("bottle", "full"), ("box", "full"), ("cups", "full"), ("bottle", "robust")])
def test_wrench_cone_agrees_with_force_feasibility(arrangements, name, mode):
    """GI inside every object's wrench cone (and on its span) exactly when forces in the
    pyramids balance it — checked on random near-level states of both kinds."""
    from upright_cli.balancing import contact_wrench_cone, split_equalities

    bc = balancing_constraints(arrangements[name], mode)
    H = contact_wrench_cone(bc).H
    sp = split_equalities(bc)
    free = np.vstack([sp.kinematic, sp.centripetal])
    rng = np.random.default_rng(3)
    verdicts = []
    for _ in range(150):
        C = Rotation.from_rotvec(rng.normal(size=3) * 0.2).as_matrix()
        a = rng.normal(size=(1, 3)) * 1.5
        if mode == "robust":  # gravito-inertial acceleration along the tray normal, either way
            a = (C.T @ np.array([0, 0, -G]) + np.array([0, 0, rng.uniform(-4.0, 12.0)]))[None]
        kin = KinematicState(C[None], np.zeros((1, 3)), np.zeros((1, 3)), a)
        gi = bc.gravito_inertial(kin)[0]
        in_cone = bool(np.all(H @ gi <= 1e-9) and np.allclose(free @ gi, 0, atol=1e-9))
        assert in_cone == (bc.static_forces(kin) is not None)
        verdicts.append(in_cone)
    assert 0.1 < np.mean(verdicts) < 0.9  # both answers occur: the check is not vacuous


def test_split_equalities_rows_are_independent_and_equivalent(arrangements):
    from upright_cli.balancing import split_equalities

    bc = balancing_constraints(arrangements["cups"], "robust")
    sp = split_equalities(bc)
    T = np.vstack(sp)
    assert T.shape == (21 + 3 + 3, 42)
    assert np.linalg.matrix_rank(sp.forces @ bc.F) == len(sp.forces)  # forces can always meet them
    np.testing.assert_allclose(np.vstack([sp.kinematic, sp.centripetal]) @ bc.F, 0, atol=1e-12)
    # h = 0 iff T h = 0: T's rows are orthonormal and span every residual the rows can have
    # (range F and the force-free part of GI), so ‖T h‖ = ‖h‖ for every h = GI(kin) - F xi —
    # leaving out any group of rows (the centripetal ones, say) makes it smaller
    np.testing.assert_allclose(T @ T.T, np.eye(len(T)), atol=1e-12)
    rng = np.random.default_rng(0)
    kin = KinematicState(Rotation.random(20, random_state=rng).as_matrix(), rng.normal(size=(20, 3)),
                         rng.normal(size=(20, 3)), rng.normal(size=(20, 3)))
    H = bc.equality(kin, rng.normal(size=(20, bc.n_xi)))
    np.testing.assert_allclose(np.linalg.norm(H @ T.T, axis=1), np.linalg.norm(H, axis=1), rtol=1e-10)
    partial = np.vstack([sp.forces, sp.kinematic])
    assert np.all(np.linalg.norm(H @ partial.T, axis=1) < np.linalg.norm(H, axis=1) * (1 - 1e-6))
    # centripetal rows vanish without rotation
    still = kin._replace(omega_e=np.zeros((20, 3)))
    np.testing.assert_allclose(bc.gravito_inertial(still) @ sp.centripetal.T, 0, atol=1e-12)
    assert np.abs(bc.gravito_inertial(kin) @ sp.centripetal.T).max() > 1e-3


def test_residual_scale_is_one_over_mass_and_root_contact_count(arrangements):
    """The bottle: 4 support points, 0.827 kg; the arch's top block touches 8 points (4 on
    each standing block), each standing block 4 + 4."""
    from upright_cli.balancing import residual_scale

    bc = balancing_constraints(arrangements["bottle"], "robust")
    np.testing.assert_allclose(residual_scale(bc), np.full(6, 1 / (0.827 * 2.0)))
    arch = balancing_constraints(arrangements["arch"], "robust")
    n = [len(arch.layout.dim[[arch.arrangement.contacts[c].first == b.name or arch.arrangement.contacts[c].second == b.name
                              for c in arch.layout.contact]]) for b in arch.arrangement.balanced_bodies]
    assert n == [8, 8, 8]
    np.testing.assert_allclose(residual_scale(arch), np.repeat(1 / (0.18 * np.sqrt(8.0)), 18))


def test_scaled_split_measures_the_scaled_residual(arrangements):
    """With a row scale w, the force-free rows of the split measure the part of diag(w) h that
    no forces can remove: ‖T_⊥ h‖ = min over free xi of ‖diag(w)(GI − F xi)‖ (least squares)."""
    from upright_cli.balancing import residual_scale, split_equalities

    bc = balancing_constraints(arrangements["arch"], "robust")
    w = residual_scale(bc)
    sp = split_equalities(bc, scale=w)
    T = np.vstack([sp.kinematic, sp.centripetal])
    rng = np.random.default_rng(5)
    kin = KinematicState(Rotation.random(6, random_state=rng).as_matrix(), rng.normal(size=(6, 3)),
                         rng.normal(size=(6, 3)), rng.normal(size=(6, 3)))
    gi = bc.gravito_inertial(kin)
    WF = w[:, None] * bc.F
    for k in range(6):
        xi = np.linalg.lstsq(WF, w * gi[k], rcond=None)[0]
        np.testing.assert_allclose(np.linalg.norm(T @ gi[k]), np.linalg.norm(w * gi[k] - WF @ xi), rtol=1e-9)


def test_force_fit_of_a_frictionless_box_misses_exactly_the_tangential_weight():
    """The one force-feasibility QP (upright_cli.feasibility): on a frictionless tray tilted by θ
    a centred box's normal forces can carry only m g cos θ; the closest fit misses the
    tangential m g sin θ exactly, and the exact problem has no solution. Level, both agree."""
    from upright_cli.feasibility import fit_forces

    bc = balancing_constraints(tall_box(mu=0.0), "full")  # mu = 0: scalar normal forces, f_n ≥ 0
    theta = 5.0
    b = bc.gravito_inertial(KinematicState.at_rest(np.stack([Ry(theta), np.eye(3)])))
    lsq, exact = fit_forces(bc.F, bc.D, b, exact=False), fit_forces(bc.F, bc.D, b, exact=True)
    assert lsq.residual[0] == pytest.approx(0.5 * G * np.sin(np.radians(theta)), rel=1e-6)
    assert lsq.residual[1] < 1e-6 and exact.residual[1] < 1e-6
    assert exact.xi[1].sum() == pytest.approx(0.5 * G, rel=1e-8)
    assert list(exact.found) == [False, True]
    assert bc.static_forces(KinematicState.at_rest(Ry(theta))) is None
    np.testing.assert_allclose(bc.balance_residual(KinematicState.at_rest(Ry(theta))), lsq.residual[:1], rtol=1e-9)


def _sampled_forces(bc, rng, n: int) -> np.ndarray:
    """n force vectors (n, n_xi), each with its own badness k in [0, 1] (cubed: most are mild):
    normal forces in [0.1, 2] less up to 1.5 k (below 0: pulling), tangential forces a random
    point of the pyramid's diamond scaled by up to 1 + 0.6 k (past 1: outside that point's
    pyramid). Other forces may still balance the same wrenches: the LP decides."""
    lay = bc.layout
    k = rng.uniform(0, 1, n) ** 3
    xi = np.zeros((n, bc.n_xi))
    for i, d, mu in zip(lay.index, lay.dim, lay.mu):
        fn = rng.uniform(0.1, 2.0, n) - k * rng.uniform(0, 1.5, n)
        xi[:, i] = fn
        if d == 3:
            u = rng.uniform(-1, 1, (n, 2))
            u /= np.maximum(np.abs(u).sum(axis=1, keepdims=True), 1e-12)
            xi[:, i + 1 : i + 3] = u * (mu * np.abs(fn) * rng.uniform(0.0, 1 + 0.6 * k))[:, None]
    return xi


def _cone_margin(cone, W: np.ndarray) -> np.ndarray:
    """How far inside the cone each wrench W (n, n_eq) is, per unit of its norm: ``−max_f (H w +
    Z z)_f / ‖w‖`` at the best loop wrench z (an LP in z, at most 1 for a tree: no z to choose)."""
    from scipy.optimize import linprog

    unit = W / np.linalg.norm(W, axis=1, keepdims=True)
    if not cone.n_loop:
        return -(unit @ cone.H.T).max(axis=1)
    out = np.empty(len(W))
    A = np.hstack([cone.Z, np.ones((len(cone.Z), 1))])  # H w + Z z + t ≤ 0, maximise t ≤ 1
    for i, w in enumerate(unit):
        res = linprog(np.r_[np.zeros(cone.n_loop), -1.0], A_ub=A, b_ub=-cone.H @ w,
                      bounds=[(None, None)] * cone.n_loop + [(None, 1.0)], method="highs")
        out[i] = res.x[-1]
    return out


@pytest.mark.parametrize("name", ["bottle", "box", "cups", "wedge", "dice", "stack3", "arch"])
@pytest.mark.parametrize("mode", ["robust", "full"])
def test_assembly_wrench_cone_agrees_with_an_lp_on_2000_wrenches(arrangements, name, mode):
    """The facets of the contact graph's edge cones, mapped to the object wrenches (stacks
    included, and the arch's loop with its loop wrenches chosen by an LP: DR6), say a wrench is
    balanced exactly when forces in the pyramids exist with F xi equal to it (an exact
    feasibility QP, which does not use the cone): 2,000 wrenches F xi of sampled forces, those
    within 1e-6 of the cone's boundary left out."""
    from upright_cli.balancing import contact_wrench_cone
    from upright_cli.feasibility import fit_forces

    bc = balancing_constraints(arrangements[name], mode)
    cone = contact_wrench_cone(bc)
    rng = np.random.default_rng(11)
    W = _sampled_forces(bc, rng, 2000) @ bc.F.T
    margin = _cone_margin(cone, W)
    keep = np.abs(margin) > 1e-6
    fit = fit_forces(bc.F, bc.D, W[keep], exact=True)
    feasible = fit.residual < 1e-7 * np.linalg.norm(W[keep], axis=1)
    np.testing.assert_array_equal(margin[keep] > 0, feasible)
    assert keep.sum() > 1500 and 0.05 < feasible.mean() < 0.95, (keep.sum(), feasible.mean())  # both answers


@pytest.mark.parametrize("mode,loop", [("full", 6), ("robust", 3)])
def test_a_loop_of_contacts_keeps_its_loop_wrenches(arrangements, mode, loop):
    """The arch's top block on two pillars closes one loop: 6 wrench directions no equation fixes
    with friction (3 frictionless: normal forces give each edge a force and two torques). Forces
    in their pyramids, mapped to loop wrenches by Z_xi, meet every facet at their own object
    wrenches; forces that push the top block's two supports against each other change z alone."""
    from upright_cli.balancing import contact_wrench_cone

    bc = balancing_constraints(arrangements["arch"], mode)
    cone = contact_wrench_cone(bc)
    assert cone.n_loop == loop and cone.Z_xi.shape == (loop, bc.n_xi)
    rng = np.random.default_rng(2)
    xi = _sampled_forces(bc, rng, 500)
    inside = (xi @ bc.D.T >= 0).all(axis=1)
    rows = xi[inside] @ bc.F.T @ cone.H.T + xi[inside] @ cone.Z_xi.T @ cone.Z.T
    assert inside.sum() > 100 and rows.max() < 1e-9
    # internal forces (F xi = 0: the pillars squeezing the top block, say) are loop wrenches alone,
    # and they reach every loop direction
    from scipy.linalg import null_space

    assert np.linalg.matrix_rank(cone.Z_xi @ null_space(bc.F), tol=1e-9) == loop
    # the trees have no loop wrenches
    assert contact_wrench_cone(balancing_constraints(arrangements["stack3"], mode)).n_loop == 0


def _boxed(box):
    return parse_arrangement(f"""
objects:
  - {{name: box, shape: cuboid, side_lengths: [0.06, 0.06, 0.2], mass: 0.5, parent: tray, com_box: {box}}}
contacts:
  - {{between: [tray, box], mu: 1.0}}
""")


@pytest.mark.parametrize("mode", ["full", "robust"])
def test_a_com_box_balances_every_corner(mode):
    """A 6 × 6 × 20 cm box at rest on a tilted tray tips over its lower edge at tan θ = (a/2) / h_c:
    16.70° with its CoM at the centre (3 cm from the edge, 10 cm up), 9.46° with a CoM box of ±1 cm
    across and ±2 cm up (the worst corner 2 cm from the edge, 12 cm up). So at 13° the box is
    balanced and its boxed self is not, at 9° both are; the boxed box is the box at its 8 corners."""
    from upright_cli.balancing import com_corners

    plain, boxed = tall_box(mu=1.0), _boxed([0.01, 0.01, 0.02])
    corners = com_corners(boxed)
    assert len(corners.bodies) == 8 and len(corners.contacts) == 8 and com_corners(plain) is plain
    np.testing.assert_allclose(sorted({tuple(b.com_e) for b in corners.bodies}),
                               sorted((x, y, 0.1 + z) for x in (-0.01, 0.01) for y in (-0.01, 0.01) for z in (-0.02, 0.02)),
                               atol=1e-12)
    ok = lambda arr, deg: balancing_constraints(arr, mode).static_forces(KinematicState.at_rest(Ry(deg))) is not None  # noqa: E731
    if mode == "robust":  # frictionless: the tray must stay level, where every corner rests on its base
        assert ok(plain, 0.0) and ok(boxed, 0.0) and not ok(plain, 2.0)
        return
    assert ok(plain, 13.0) and not ok(boxed, 13.0)
    assert ok(plain, 9.0) and ok(boxed, 9.0)
    assert ok(plain, 16.6) and not ok(plain, 16.8) and ok(boxed, 9.4) and not ok(boxed, 9.6)  # the thresholds


@pytest.mark.parametrize("obj,box,needle", [
    ("box", "[0.04, 0, 0]", "corners outside the object"),
    ("box", "[-0.01, 0, 0]", "com_box"),
    ("lid", "[0.01, 0, 0]", "only for an object that rests on the tray with nothing resting on it"),
    ("box", "[0.01, 0, 0]", "only for an object that rests on the tray with nothing resting on it"),
])
def test_a_com_box_out_of_bounds_or_under_another_object_is_refused(obj, box, needle):
    from upright_cli.errors import ArrangementError

    text = f"""
objects:
  - {{name: box, shape: cuboid, side_lengths: [0.06, 0.06, 0.2], mass: 0.5, parent: tray{', com_box: ' + box if obj == 'box' else ''}}}
  - {{name: lid, shape: cuboid, side_lengths: [0.06, 0.06, 0.01], mass: 0.05, parent: box{', com_box: ' + box if obj == 'lid' else ''}}}
contacts:
  - {{between: [tray, box], mu: 1.0}}
  - {{between: [box, lid], mu: 1.0}}
"""
    if needle.startswith("corners") or needle == "com_box":  # a lone box: only the box's own bounds
        text = text.replace("  - {name: lid", "#").replace("  - {between: [box, lid], mu: 1.0}", "")
    with pytest.raises(ArrangementError, match="com_box") as e:
        parse_arrangement(text, "t.yaml")
    assert needle in str(e.value) and "object '" in str(e.value)


def test_a_frictionless_com_box_with_height_forbids_accelerating_along_the_tray():
    """Robust mode's corners are frictionless: a level tray accelerating at a along x balances the
    plain box with the tilting angular acceleration α_y = −a / h_c (its CoM's tangential
    gravito-inertial acceleration then vanishes), but no α_y balances corners 4 cm apart in
    height; with no height to the box the corners stay balanceable. Only the tall box is flagged."""
    from upright_cli.balancing import com_box_warnings, unmovable_com_boxes

    plain, tall, flat = tall_box(mu=1.0), _boxed([0.01, 0.01, 0.02]), _boxed([0.01, 0.01, 0.0])
    a, h_c = 0.5, 0.1

    def ok(arr, alpha_y):
        state = KinematicState(np.eye(3)[None], np.zeros((1, 3)), np.array([[0.0, alpha_y, 0.0]]),
                               np.array([[a, 0.0, 0.0]]))
        return balancing_constraints(arr, "robust").static_forces(state) is not None

    assert ok(plain, -a / h_c) and not ok(plain, 0.0)
    assert not any(ok(tall, al) for al in np.linspace(-2 * a / h_c, 0.0, 41))
    assert ok(flat, -a / h_c)
    assert unmovable_com_boxes(tall, balancing_constraints(tall, "robust")) == ["box"]
    assert unmovable_com_boxes(tall, balancing_constraints(tall, "full")) == []
    assert unmovable_com_boxes(flat, balancing_constraints(flat, "robust")) == []
    assert len(com_box_warnings(tall, balancing_constraints(tall, "robust"))) == 1
