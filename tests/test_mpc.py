"""The balancing MPC: exact dynamics, converged plans that respect every constraint, solver
agreement, and failure handling."""

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from upright_cli.arrangement import load_arrangement
from upright_cli.balancing import KinematicState, balancing_constraints
from upright_cli.mpc import MPC, load_config
from upright_cli.errors import UprightError
from upright_cli.mpc.config import ConfigError
from upright_cli.mpc.constraints import ForceFreeBand, FrictionPyramid, SelfCollision, WrenchCone
from upright_cli.mpc.model import discrete_dynamics, integrate, split_state

NQ = 9  # the default robot's joints (the paper's: base x, y, yaw and the UR10's six)
NX = 3 * NQ
from upright_cli.mpc.solvers import make_solver
from upright_cli.robot import goal_from_offset, home_state, shared_robot

ARR = Path(__file__).resolve().parent.parent / "arrangements"
GOALS = [(-2.0, 1.0, 0.0), (2.0, 0.0, -0.25), (0.0, -2.0, 0.25)]  # the authors' goals


@pytest.fixture(scope="module")
def robot():
    return shared_robot()


@pytest.fixture(scope="module")
def arrangements():
    return {n: load_arrangement(ARR / f"{n}.yaml") for n in ("bottle", "cups")}


def make_mpc(robot, arr, mode, goal=(2.0, 0.0, -0.25), **cfg):
    update = {k: cfg.pop(k) for k in list(cfg) if cfg[k] is None}  # explicit None: switch off
    return MPC(robot, arr, load_config(mode=mode, **cfg).model_copy(update=update), goal_from_offset(robot, goal))


def test_discretisation_is_the_exact_flow_of_the_triple_integrator():
    """exp([[Ac, Bc], [0, 0]] h) of the continuous system x' = Ac x + Bc u holds u constant."""
    h = 0.1
    Ac = np.zeros((NX, NX))
    Ac[:NQ, NQ : 2 * NQ] = np.eye(NQ)
    Ac[NQ : 2 * NQ, 2 * NQ :] = np.eye(NQ)
    Bc = np.vstack([np.zeros((2 * NQ, NQ)), np.eye(NQ)])
    M = scipy.linalg.expm(np.block([[Ac, Bc], [np.zeros((NQ, NX + NQ))]]) * h)
    A, B = discrete_dynamics(h, NQ)
    np.testing.assert_allclose(A, M[:NX, :NX], atol=1e-14)
    np.testing.assert_allclose(B, M[:NX, NX:], atol=1e-14)
    rng = np.random.default_rng(0)
    x, u = rng.normal(size=NX), rng.normal(size=NQ)
    np.testing.assert_allclose(integrate(x, u, h), A @ x + B @ u, atol=1e-14)


def _with_slack(cfg, **slack):
    return cfg.model_copy(update={"slack": cfg.slack.model_copy(update=slack)})


@pytest.mark.parametrize("goal", GOALS)
@pytest.mark.parametrize("mode,equalities", [("robust", "exact"), ("robust", "soft"), ("full", "soft")])
@pytest.mark.parametrize("name", ["bottle", "cups"])
def test_converged_plan_respects_every_constraint(robot, arrangements, name, mode, equalities, goal):
    arr = arrangements[name]
    mpc = MPC(robot, arr, _with_slack(load_config(mode=mode), equalities=equalities), goal_from_offset(robot, goal))
    x0 = home_state(robot)
    plan, results = mpc.plan(x0)
    assert mpc.converged(results), [r.status for r in results[-3:]]
    lim = robot.limits
    X = plan.X[1:]
    assert np.all(X[:, :NQ] <= lim.q_max + 1e-9) and np.all(X[:, :NQ] >= lim.q_min - 1e-9)
    assert np.all(np.abs(X[:, NQ : 2 * NQ]) <= lim.v_max + 1e-7)
    assert np.all(np.abs(X[:, 2 * NQ :]) <= lim.a_max + 1e-7)
    assert np.all(np.abs(plan.U) <= lim.j_max + 1e-7)
    np.testing.assert_allclose(plan.X[0], x0, atol=1e-9)
    # the controller's own account: hard equalities to 1e-6, inequalities hold, no slack
    ev = mpc.evaluate(plan, x0)
    assert ev.balance_eq_max < 1e-6 and ev.friction_min > -1e-7 and plan.S.max() < 1e-7
    # independent account: forces within the friction pyramids balance every object at every
    # planned node (a least-squares QP over the forces, whatever the MPC's formulation)
    ee = robot.ee_kinematics(plan.X[:, :NQ], plan.X[:, NQ : 2 * NQ], plan.X[:, 2 * NQ :], derivatives=False)
    kin = KinematicState(*(a[1:] for a in (ee.C_we, ee.omega_e, ee.alpha_e, ee.a_e)))
    residual = balancing_constraints(arr, mode).balance_residual(kin)
    if mode == "full":
        assert residual.max() < 1e-5
    elif equalities == "exact" and name == "bottle":
        assert residual.max() < 1e-5
    elif equalities == "exact":
        # cups, frictionless: exact balance would forbid any rotation of the tray (see
        # balancing.split_equalities); what is left is the centripetal term m |omega|² |c|
        omega2 = np.linalg.norm(kin.omega_e, axis=1) ** 2
        assert np.all(residual <= 7 * 0.2 * omega2 * 0.15 + 1e-6)
        assert residual.max() > 1e-6  # not vacuous: the plan does rotate the tray
    else:
        # soft: the frictionless model is broken a little where that buys progress (a few mN,
        # not vacuous), and the objects' real friction (mu - margin) absorbs every bit of it
        assert 1e-4 < residual.max() < 0.05
        assert balancing_constraints(arr, "full").balance_residual(kin).max() < 1e-5
    # and the EE moves toward the goal
    d = np.linalg.norm(ee.r_ew_w - mpc.r_dw_w, axis=1)
    assert d[-1] < 0.3 * d[0]


@pytest.mark.parametrize("name", ["arch", "dice", "stack3"])
def test_soft_robust_mode_moves_stacks(robot, name):
    """Stacked objects with mu = 0 between them: exact frictionless balance forbids every tilting
    acceleration, so the exact model cannot move the stack; the soft model moves it, and every
    node it plans is balanced by the objects' real friction (mu - margin)."""
    arr = load_arrangement(ARR / f"{name}.yaml")
    r_d = goal_from_offset(robot, GOALS[0])
    d = {}
    for eq in ("exact", "soft"):
        mpc = MPC(robot, arr, _with_slack(load_config(mode="robust"), equalities=eq), r_d)
        plan, _ = mpc.plan(home_state(robot))
        ee = robot.ee_kinematics(plan.X[:, :NQ], plan.X[:, NQ : 2 * NQ], plan.X[:, 2 * NQ :], derivatives=False)
        d[eq] = np.linalg.norm(ee.r_ew_w - r_d, axis=1)
        if eq == "soft":
            kin = KinematicState(*(a[1:] for a in (ee.C_we, ee.omega_e, ee.alpha_e, ee.a_e)))
            assert balancing_constraints(arr, "full").balance_residual(kin).max() < 1e-5
    assert d["exact"][-1] > 0.95 * d["exact"][0]
    assert d["soft"][-1] < 0.3 * d["soft"][0]


@pytest.mark.parametrize("name", ["bottle", "stack3", "dice", "arch"])
@pytest.mark.parametrize("mode", ["robust", "full"])
def test_force_and_cone_formulations_plan_alike(robot, arrangements, mode, name):
    """Eliminating the forces through wrench cones is exact: with the force weight (the only
    term the cone formulation drops) made negligible, both formulations find the same plan —
    single objects, stacks through their contact graph's cones, and the arch's loop with its
    loop wrenches as variables (DR6)."""
    from upright_cli.mpc.config import Weights

    if name not in arrangements:
        arrangements = dict(arrangements, **{name: load_arrangement(ARR / f"{name}.yaml")})
    plans = {}
    for form in ("forces", "cone"):
        mpc = make_mpc(robot, arrangements[name], mode, balancing=form, weights=Weights(force=1e-9).model_dump())
        assert mpc.cone == (form == "cone")
        plans[form], results = mpc.plan(home_state(robot), max_iterations=200, tol=1e-6)
        assert mpc.converged(results, tol=1e-6)
    # states agree to 2e-3 (accelerations are up to 10 rad/s², where the flat optimum leaves ~1e-3)
    np.testing.assert_allclose(plans["forces"].X, plans["cone"].X, atol=2e-3)


@pytest.mark.parametrize("name,mode", [("arch", "full"), ("arch", "robust"), ("stack3", "robust")])
def test_force_and_cone_formulations_roll_out_alike(robot, arrangements, name, mode):
    """30 closed-loop updates (one SQP step each, the real-time iteration) from the same measured
    states: the cone QP on daqp (loop wrenches for the arch) plans the states the force QP plans on
    piqp, within 5e-4 at every update, while balancing itself moves them by far more (the
    unbalanced plan from the same states).

    The QPs are solved to 1e-10, not the default 1e-7: the cost is nearly flat in the last
    nodes' accelerations, where piqp's 1e-7 alone moved the plans apart by up to 1.1e-2 on one
    CPU and 3e-3 on another; at 1e-10 the worst of the three cases is 4.7e-5. The test is of
    the formulations, not of a solver's tolerance."""
    from upright_cli.mpc.config import Weights

    if name not in arrangements:
        arrangements = dict(arrangements, **{name: load_arrangement(ARR / f"{name}.yaml")})
    w = Weights(force=1e-9).model_dump()
    tight = {"weights": w, "qp_tolerance": 1e-10}
    mpcs = {f: make_mpc(robot, arrangements[name], mode, balancing=f, **tight) for f in ("forces", "cone")}
    mpcs["none"] = make_mpc(robot, arrangements[name], "none", **tight)
    assert mpcs["cone"].solver_name == "daqp" and mpcs["forces"].solver_name == "piqp"
    x, worst, apart = home_state(robot), 0.0, 0.0
    for i in range(30):
        t = 0.01 * i
        assert all(m.update(t, x).success for m in mpcs.values())
        worst = max(worst, np.abs(mpcs["forces"].plan_.X - mpcs["cone"].plan_.X).max())
        apart = max(apart, np.abs(mpcs["forces"].plan_.X - mpcs["none"].plan_.X).max())
        x = mpcs["forces"].plan_.state(t + 0.01)
    assert worst < 5e-4 and apart > 200 * worst, (worst, apart)


def test_a_com_box_plan_is_balanced_at_every_corner(robot):
    """A tall box whose CoM may be ±1 cm across and ±2 cm up from its centre, planned to
    convergence in full mode: with the box (its 8 corners, docs/design.md §CoM-robust balancing)
    every node balances the box at every corner with the real friction; planned for the centre
    alone, some nodes do not (the plan leans on the centre's margins)."""
    import dataclasses

    from upright_cli.arrangement import parse_arrangement

    boxed = parse_arrangement("""
objects:
  - {name: box, shape: cuboid, side_lengths: [0.06, 0.06, 0.2], mass: 0.5, parent: tray, com_box: [0.01, 0.01, 0.02]}
contacts:
  - {between: [tray, box], mu: 0.5, mu_margin: 0.05}
""")
    plain = dataclasses.replace(boxed, bodies=tuple(dataclasses.replace(b, com_box=None) for b in boxed.bodies))
    corners = balancing_constraints(boxed, "full")
    worst = {}
    for name, arr in (("boxed", boxed), ("plain", plain)):
        mpc = make_mpc(robot, arr, "full")
        plan, results = mpc.plan(home_state(robot))
        assert mpc.converged(results)
        ee = robot.ee_kinematics(plan.X[:, :NQ], plan.X[:, NQ : 2 * NQ], plan.X[:, 2 * NQ :], derivatives=False)
        kin = KinematicState(*(a[1:] for a in (ee.C_we, ee.omega_e, ee.alpha_e, ee.a_e)))
        worst[name] = corners.balance_residual(kin).max()
    assert worst["boxed"] < 1e-5 and worst["plain"] > 1e-2, worst


def test_none_mode_plan_violates_balancing(robot, arrangements):
    arr = arrangements["bottle"]
    mpc = make_mpc(robot, arr, "none")
    plan, results = mpc.plan(home_state(robot))
    assert mpc.converged(results)
    ee = robot.ee_kinematics(plan.X[:, :NQ], plan.X[:, NQ : 2 * NQ], plan.X[:, 2 * NQ :], derivatives=False)
    kin = KinematicState(ee.C_we, ee.omega_e, ee.alpha_e, ee.a_e)
    full = balancing_constraints(arr, "full")
    infeasible = [k for k in range(len(plan.X)) if full.static_forces(KinematicState(*(a[k : k + 1] for a in kin))) is None]
    assert len(infeasible) >= 3  # the unconstrained plan would spill the bottle at several nodes


@pytest.mark.parametrize("name,mode", [("bottle", "robust"), ("cups", "full"), ("bottle", "full")])
def test_objective_decreases_over_sqp_iterations(robot, arrangements, name, mode):
    mpc = make_mpc(robot, arrangements[name], mode)
    x0 = home_state(robot)
    _, results = mpc.plan(x0)
    costs = np.array([r.cost for r in results])
    assert len(costs) >= 3
    assert np.all(np.diff(costs) <= 1e-9 * costs[:-1])
    assert costs[-1] < 0.9 * mpc.cost(mpc.initial_guess(x0))  # standing still costs more


@pytest.fixture(scope="module")
def sample_qp(robot, arrangements):
    """A QP from the middle of a closed-loop rollout of the robust bottle."""
    mpc = make_mpc(robot, arrangements["bottle"], "robust")
    x = home_state(robot)
    for i in range(30):
        mpc.update(0.01 * i, x)
        x = mpc.plan_.state(0.01 * (i + 1))
    z = mpc.shifted(mpc.plan_, 0.3)
    return mpc.problem.assemble(mpc.problem.point(z, 0.3), x)


def assert_same_optimum(qp, solver):
    ref = make_solver("piqp-ldlt", 1e-9).solve(qp)
    sol = make_solver(solver, 1e-9).solve(qp)
    assert sol.success, sol.status
    assert np.abs(sol.x - ref.x).max() < 1e-4
    assert qp.violation(sol.x) < 1e-6
    assert abs(qp.objective(sol.x) - qp.objective(ref.x)) <= 1e-6 * max(1.0, abs(qp.objective(ref.x)))


@pytest.mark.parametrize("solver", ["piqp", "piqp-multistage", "clarabel", "osqp", "proxqp"])
def test_every_backend_finds_the_same_optimum(robot, arrangements, solver):
    """The first QP from home in `none` mode: dynamics, limits and EE tracking."""
    mpc = make_mpc(robot, arrangements["bottle"], "none", min_tray_height=None, self_collision=False)
    x = home_state(robot)
    assert_same_optimum(mpc.problem.assemble(mpc.problem.point(mpc.initial_guess(x), 0.0), x), solver)


@pytest.mark.parametrize("solver", ["piqp", "piqp-multistage", "clarabel", "proxqp"])
def test_backends_agree_on_a_balancing_qp(sample_qp, solver):
    """Mid-rollout robust-bottle QP. OSQP (first-order ADMM) does not reach 1e-4 on this badly
    scaled problem (jerk weight 1e-4 beside slack weight 100) within 20 000 iterations; the
    interior-point and proximal solvers agree."""
    assert_same_optimum(sample_qp, solver)


def test_infeasible_qp_keeps_the_previous_plan(robot, arrangements):
    mpc = make_mpc(robot, arrangements["bottle"], "robust")
    x = home_state(robot)
    assert mpc.update(0.0, x).success
    before = mpc.plan_
    wild = x.copy()
    wild[NQ : 2 * NQ] = 50.0  # far past every velocity limit: no jerk brings it back in 0.1 s
    r = mpc.update(0.01, wild)
    assert not r.success and r.status
    assert mpc.plan_ is before
    # and the controller carries on once the measurement is sane again
    assert mpc.update(0.02, before.state(0.02)).success


def test_shifted_warm_start(robot, arrangements):
    mpc = make_mpc(robot, arrangements["bottle"], "robust")
    mpc.update(0.0, home_state(robot))
    plan = mpc.plan_
    same = mpc.unpack(mpc.shifted(plan, plan.t0))
    np.testing.assert_allclose(same[0], plan.X, atol=1e-12)
    one = mpc.unpack(mpc.shifted(plan, plan.t0 + plan.dt))
    np.testing.assert_allclose(one[0][:-1], plan.X[1:], atol=1e-10)
    np.testing.assert_allclose(one[1][:-1], plan.U[1:], atol=1e-12)


def test_policy_command_integrates_the_planned_jerk(robot, arrangements):
    mpc = make_mpc(robot, arrangements["bottle"], "robust")
    mpc.update(0.0, home_state(robot))
    plan = mpc.plan_
    t = 0.137
    u, a, v = plan.command(t)
    k = 1
    x = integrate(plan.X[k], plan.U[k], t - k * plan.dt)
    np.testing.assert_allclose(u, plan.U[k])
    np.testing.assert_array_equal(plan.jerk(t), plan.U[k])
    assert not plan.jerk(plan.t0 + len(plan.U) * plan.dt).any()  # past the horizon: no jerk
    np.testing.assert_allclose(a, x[2 * NQ :], atol=1e-12)
    np.testing.assert_allclose(v, x[NQ : 2 * NQ], atol=1e-12)
    # and the state at the next node is the node itself (exact integration)
    np.testing.assert_allclose(plan.state(2 * plan.dt), plan.X[2], atol=1e-10)


def test_problem_sizes(robot, arrangements):
    """Robust bottle: 21 x 27 states, 20 x 9 jerks, 21 x 4 scalar forces and 21 balancing
    slacks (+ 21 for the ground and self-collision rows, which have their own); with the forces
    eliminated, the bottle's 4 support points give 4 wrench-cone facets per node."""
    mpc = make_mpc(robot, arrangements["bottle"], "robust", balancing="forces", min_tray_height=None,
                   self_collision=False)
    assert mpc.problem.nz == 21 * 27 + 20 * 9 + 21 * 4 + 21
    assert make_mpc(robot, arrangements["bottle"], "robust", balancing="forces").problem.nz == mpc.problem.nz + 21
    cone = make_mpc(robot, arrangements["bottle"], "robust", min_tray_height=None, self_collision=False).problem
    assert cone.cone and cone.nz == 21 * 27 + 20 * 9 + 21 and cone.block(WrenchCone).rows == 4
    full = make_mpc(robot, arrangements["cups"], "full", balancing="forces").problem
    assert full.nf == 84 and full.block(FrictionPyramid).rows == 112


def test_config_errors(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("horizon: 2.0\nweights: {ee_position: 1.0, colour: 3}\n")
    with pytest.raises(ConfigError, match=r"c.yaml: field 'weights.colour': unknown key"):
        load_config(f)
    f.write_text("dt: fast\n")
    with pytest.raises(ConfigError, match="field 'dt'"):
        load_config(f)
    f.write_text("horizon: 2.05\n")
    with pytest.raises(ConfigError, match="whole number"):
        load_config(f)
    cfg = load_config(None, mode="full")
    assert (cfg.mode, cfg.n_nodes, cfg.weights.joint_velocity) == ("full", 20, 0.1)


def test_tray_stays_above_the_ground(robot, arrangements):
    """A goal 0.9 m below the home tray (0.729 m up) lies under the floor: the plan stops at the
    minimum tray height instead."""
    mpc = make_mpc(robot, arrangements["bottle"], "robust", goal=(0.0, 0.0, -0.9))
    plan, results = mpc.plan(home_state(robot))
    assert mpc.converged(results)
    ee = robot.ee_kinematics(plan.X[:, :NQ], plan.X[:, NQ : 2 * NQ], plan.X[:, 2 * NQ :], derivatives=False)
    assert ee.r_ew_w[:, 2].min() > 0.05 - 1e-6
    assert ee.r_ew_w[-1, 2] < 0.06  # and it does go down as far as allowed


def test_static_obstacle_is_avoided(robot, arrangements):
    """A ball in the straight path: the obstacle-free plan would pass through it (so the test is
    not vacuous); with the ball in the MPC every collision distance stays ≥ 0."""
    from upright_cli.mpc import Obstacle

    ball = Obstacle("ball", np.array([1.5, 1.17, 0.9]), 0.2)  # above the tray's straight path
    r_d = goal_from_offset(robot, (2.0, 0.0, -0.25))
    free = MPC(robot, arrangements["bottle"], load_config(mode="robust"), r_d).plan(home_state(robot))[0]
    r_s, _ = robot.sphere_positions(free.X[:, :NQ], jacobians=False)
    radii = np.array([s.radius for s in robot.spheres])
    assert (np.linalg.norm(r_s - ball.r_ow_w, axis=-1) - radii - ball.radius).min() < -0.1
    mpc = MPC(robot, arrangements["bottle"], load_config(mode="robust"), r_d, obstacles=[ball])
    plan, results = mpc.plan(home_state(robot))
    assert mpc.converged(results)
    r_s, _ = robot.sphere_positions(plan.X[:, :NQ], jacobians=False)
    assert (np.linalg.norm(r_s - ball.r_ow_w, axis=-1) - radii - ball.radius).min() > -1e-6
    assert mpc.evaluate(plan).balance_eq_max < 1e-6


def test_self_collision_pairs_are_clear_at_home(robot, arrangements):
    """The objects' sphere against forearm, shoulder and base: four pairs, each more than 10 cm
    clear at home (their Jacobian: tests/test_constraints.py)."""
    mpc = make_mpc(robot, arrangements["bottle"], "robust")
    block = mpc.problem.block(SelfCollision)
    assert block.rows == 4
    point = mpc.problem.point(mpc.initial_guess(home_state(robot)), 0.0, derivatives=False)
    assert (block.value(point) > 0.1).all()


def test_slack_grouping_per_row(robot, arrangements):
    """grouping: row gives every softened balancing row its own slack (full cups with forces:
    112 pyramid rows per node) while the collision slack stays one per node; the first QP's
    solution satisfies each row with its own slack."""
    cfg = load_config(mode="full", balancing="forces")
    node = MPC(robot, arrangements["cups"], cfg, goal_from_offset(robot, GOALS[0]))
    row = MPC(robot, arrangements["cups"], _with_slack(cfg, grouping="row", linear=0.0), goal_from_offset(robot, GOALS[0]))
    z = row.initial_guess(home_state(robot))
    node, row = node.problem, row.problem
    assert node.ns == 2 and row.ns == 112 + 1
    assert row.nz == node.nz + 21 * 111
    x = home_state(robot)
    qp = row.assemble(row.point(z, 0.0), x)
    sol = make_solver("piqp", 1e-9).solve(qp)
    assert sol.success and qp.violation(sol.x) < 1e-7
    _, _, XI, S = row.unpack(z + sol.x)  # the QP solves for the step
    fric = row.block(FrictionPyramid)
    assert row.layout.slacks[row.blocks.index(fric)] == slice(0, 112)
    np.testing.assert_array_less(-1e-7, XI @ row.bc.D.T + S[:, :112])


def test_soft_equalities_move_force_free_rows_into_least_squares(robot):
    arr = load_arrangement(ARR / "arch.yaml")
    r_d = goal_from_offset(robot, GOALS[0])
    soft = MPC(robot, arr, load_config(mode="robust"), r_d).problem
    exact = MPC(robot, arr, _with_slack(load_config(mode="robust"), equalities="exact"), r_d).problem
    assert soft.block(ForceFreeBand) is None
    assert len(soft.T_c) == exact.block(ForceFreeBand).rows + len(exact.T_c) > len(exact.T_c)


@pytest.mark.parametrize("name,mode,equalities,balancing", [
    ("bottle", "robust", "soft", "auto"),     # wrench-cone facets
    ("arch", "robust", "exact", "forces"),    # exact force-free rows and scalar forces
    ("arch", "full", "soft", "auto"),         # wrench-cone facets and loop wrenches
    ("cups", "full", "soft", "forces"),       # friction pyramids
])
def test_balancing_and_collision_rows_never_share_a_slack(robot, name, mode, equalities, balancing):
    """Per node, every softened balancing row leans on the node's balancing slack and every
    ground or self-collision row on the collision slack, never the other (one per node each)."""
    arr = load_arrangement(ARR / f"{name}.yaml")
    cfg = _with_slack(load_config(mode=mode, balancing=balancing), equalities=equalities)
    mpc = MPC(robot, arr, cfg, goal_from_offset(robot, GOALS[0])).problem
    G = mpc.pat_G.matrix().tocsr()
    k, L = 3, mpc.layout
    slack_cols = {int(L.so[k]): "balancing", int(L.so[k] + L.n_sbal): "collision"}
    assert len(slack_cols) == 2 and mpc.ns == 2
    rows = {"balancing": [], "collision": []}
    for i, b in enumerate(mpc.blocks):
        if b.slack is not None:
            rows[b.slack] += range(L.rows[i][k], L.rows[i][k] + b.rows * (2 if b.kind == "band" else 1))
    bal_rows, col_rows = rows["balancing"], rows["collision"]
    assert bal_rows and col_rows
    for rows, kind in ((bal_rows, "balancing"), (col_rows, "collision")):
        for r in rows:
            used = {slack_cols[c] for c in G.indices[G.indptr[r]:G.indptr[r + 1]] if c in slack_cols}
            assert used == {kind}, (r, used)


def test_unsafe_solutions_are_recognised(sample_qp):
    """The solver's solution of a real balancing QP is accepted; the same with a jerk pushed past
    its limit, a NaN, or a broken equality row is not."""
    from upright_cli.mpc.controller import unsafe_solution

    sol = make_solver("piqp", 1e-7).solve(sample_qp)
    assert sol.success and unsafe_solution(sample_qp, sol.x, 1e-7) == ""
    hi = np.flatnonzero(np.isfinite(sample_qp.ub))
    past = sol.x.copy()
    past[hi[0]] = sample_qp.ub[hi[0]] + 1e-3 * (1 + abs(sample_qp.ub[hi[0]]))
    assert "bound" in unsafe_solution(sample_qp, past, 1e-7)
    nan = sol.x.copy()
    nan[0] = np.nan
    assert "not finite" in unsafe_solution(sample_qp, nan, 1e-7)
    # move a variable with no bound that appears in an equality row (a slack-free dynamics row)
    free = np.flatnonzero(~np.isfinite(sample_qp.lb) & ~np.isfinite(sample_qp.ub))
    col = next(j for j in free if sample_qp.A[:, j].nnz)
    broken = sol.x.copy()
    broken[col] += 1.0
    assert "row" in unsafe_solution(sample_qp, broken, 1e-7)


class _BrokenObstacle:
    """An obstacle whose predicted position is not finite (a broken estimator, say)."""

    name, radius = "broken", 0.1

    def __init__(self, value=np.nan):
        self.value = value

    def nearest(self, t, tau, r_s, names):
        return np.full(r_s.shape, self.value)


@pytest.mark.parametrize("solver", ["piqp", "daqp"])
@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_a_non_finite_obstacle_never_becomes_the_plan(robot, arrangements, solver, value):
    cfg = load_config(mode="robust", solver=solver)
    x = home_state(robot)
    mpc = MPC(robot, arrangements["bottle"], cfg, goal_from_offset(robot, (2.0, 0.0, -0.25)))
    assert mpc.update(0.0, x).success
    good = mpc.plan_
    broken = MPC(robot, arrangements["bottle"], cfg, goal_from_offset(robot, (2.0, 0.0, -0.25)), (_BrokenObstacle(value),))
    broken.adopt(good)
    r = broken.update(0.01, good.state(0.01))
    assert not r.success and broken.plan_ is good and "not finite" in r.status, r.status
    assert np.all(np.isfinite(broken.plan_.U))


def test_the_registry_names_every_solver_once(robot, arrangements):
    """Every name the configuration accepts but auto is a backend of the registry; auto is
    resolved by one rule (daqp without contact-force variables, piqp with them), and each
    backend solves a QP of the transcription it was made for to the same optimum."""
    from upright_cli.mpc.config import SOLVERS
    from upright_cli.mpc.solvers import BACKENDS, Backend, make_backend, resolve

    assert set(BACKENDS) == set(SOLVERS) - {"auto"}
    assert resolve("auto", has_forces=False) == "daqp" and resolve("auto", has_forces=True) == "piqp"
    assert all(resolve(n, True) == n for n in BACKENDS)
    with pytest.raises(UprightError, match="unknown QP solver 'cvxopt'"):
        resolve("cvxopt", True)
    # the QP every backend solves (osqp only reaches it without balancing rows)
    mpc = make_mpc(robot, arrangements["bottle"], "none", min_tray_height=None, self_collision=False)
    x = home_state(robot)
    p = mpc.problem.point(mpc.initial_guess(x), 0.0)
    ref = make_solver("piqp-ldlt", 1e-9).solve(mpc.problem.assemble(p, x))
    for name in BACKENDS:
        backend = make_backend(name, mpc.problem, 1e-9)
        assert isinstance(backend, Backend) and (backend.condenser is not None) == (name == "daqp")
        step = backend.step(p, x)
        assert step.solution.success and not step.solution.fallback, (name, step.solution.status)
        assert np.abs(step.solution.x - ref.x).max() < 1e-4, name
        assert step.t_assemble > 0 and step.t_solve > 0


# ---- the objective's gradient and Gauss–Newton Hessian against finite differences ----------------

def _objective_point(robot, name, mode, balancing, reference=False):
    """A transcription and a point away from rest (moving, with forces and positive slacks),
    with the quadratic tracking cost: the random point puts nodes past the Huber knee, which is
    not a sum of squares (its gradient is checked in test_far_goals). ``reference``: a random
    per-node reference (r_d, q_d, v_d, a_d, u_d) and a joint-position weight, as a task sets."""
    cfg = load_config(mode=mode, balancing=balancing).model_copy(update={"tracking_saturation": None})
    if reference:
        cfg = cfg.model_copy(update={"weights": cfg.weights.model_copy(update={"joint_position": 3.0})})
    mpc = MPC(robot, load_arrangement(ARR / f"{name}.yaml"), cfg, goal_from_offset(robot, GOALS[0]))
    tr = mpc.problem
    x = home_state(robot)
    rng = np.random.default_rng(4)
    if reference:
        n = (tr.N + 1, tr.nq)
        mpc.set_reference(goal_from_offset(robot, GOALS[0]) + 0.3 * rng.standard_normal((tr.N + 1, 3)),
                          *(rng.standard_normal(n) for _ in range(4)))
    X, U, XI, S = tr.unpack(mpc.initial_guess(x) + 0.05 * rng.standard_normal(tr.nz))
    X[:, tr.nq :] *= 10
    return tr, x, tr.pack(X, U, XI, np.abs(S) + 0.01)


def _node_residuals(tr, z) -> list[np.ndarray]:
    """The objective as 0.5 ‖r‖² + rho_1 Σ s, r written out here node by node: EE error, joint
    positions, velocities, accelerations, jerks, forces (or loop wrenches), slacks (weights dt w /
    rho_2), the least-squares balancing rows (nodes 1…N) and node 0's balancing (its forces', in
    the force formulation)."""
    cfg = tr.cfg
    w, sl, dt = cfg.weights, cfg.slack, cfg.dt
    p = tr.point(z, 0.0, derivatives=False)
    q, v, a = split_state(p.X)
    ref = tr.reference  # a goal point's: every node's r_d the goal, the rest zero
    e = p.ee.r_ew_w - ref.r_dw_w
    hc = tr.residual.value(p) @ tr.T_c.T if len(tr.T_c) else np.zeros((tr.N + 1, 0))
    out = []
    for k in range(tr.N + 1):
        parts = [np.sqrt(dt * w.ee_position) * e[k], np.sqrt(dt * w.joint_position) * (q[k] - ref.q_d[k]),
                 np.sqrt(dt * w.joint_velocity) * (v[k] - ref.v_d[k]),
                 np.sqrt(dt * w.joint_acceleration) * (a[k] - ref.a_d[k]),
                 np.sqrt(dt * w.jerk) * (p.U[k] - ref.u_d[k]) if k < tr.N else np.zeros(0),
                 np.sqrt(dt * w.force) * p.XI[k],
                 np.sqrt(sl.quadratic) * p.S[k], np.sqrt(sl.quadratic) * hc[k] if k else np.zeros(0)]
        if k == 0 and tr.forces:  # node 0's balance on its forces (loop wrenches have none)
            kin0 = type(p.kin)(*(c[:1] for c in p.kin))
            parts.append(np.sqrt(sl.initial_balance) * tr.bc.equality(kin0, p.XI[:1])[0])
        out.append(np.concatenate(parts))
    return out


def _fd_residual_jacobian(tr, z, h=1e-6) -> tuple[np.ndarray, np.ndarray]:
    """r (m,) and dr/dz (m, nz) by central differences. Node k's residuals depend on node k's
    variables alone, so one variable is moved at every node at once."""
    L = tr.layout
    r0 = _node_residuals(tr, z)
    starts = np.cumsum([0] + [len(r) for r in r0])
    J = np.zeros((starts[-1], tr.nz))
    for cols in (L.ix, L.iu, L.if_, L.is_):  # (nodes, width) column indices of one kind
        for j in range(cols.shape[1]):
            dz = np.zeros(tr.nz)
            dz[cols[:, j]] = h
            rp, rm = _node_residuals(tr, z + dz), _node_residuals(tr, z - dz)
            for k in range(len(cols)):
                J[starts[k] : starts[k + 1], cols[k, j]] = (rp[k] - rm[k]) / (2 * h)
    return np.concatenate(r0), J


@pytest.mark.parametrize("name, mode, balancing, reference", [("arch", "robust", "auto", False),
                                                              ("cups", "full", "forces", False),
                                                              ("bottle", "robust", "auto", True)])
def test_objective_gradient_and_gauss_newton_hessian_match_finite_differences(robot, name, mode, balancing, reference):
    """At a point away from rest: the QP's gradient c against central differences of the cost
    along random directions, and entry by entry against Jᵀ r (+ rho_1 on the slacks) with J the
    finite-difference Jacobian of the residuals r; the QP's Hessian P against Jᵀ J (what
    Gauss–Newton means) and the condensed path's factors ``diag(D) + FᵀF`` against P. Node 0's
    state is fixed by the initial-state rows (its step is x̂ − x_0 whatever the objective), so
    its columns are left out — there the objective deliberately drops node 0's balancing. With
    ``reference``: a task's per-node reference and a joint-position weight."""
    tr, x, z = _objective_point(robot, name, mode, balancing, reference)
    assert len(tr.T_c) or tr.nf  # least-squares rows (arch, bottle) or node 0's force penalty (cups)
    assert tr.nf == {"arch": 3, "cups": 84, "bottle": 0}[name]  # the arch's loop wrenches, the cups' forces
    p = tr.point(z, 0.0)
    qp = tr.assemble(p, x)
    r, J = _fd_residual_jacobian(tr, z)
    L, sl = tr.layout, tr.cfg.slack
    lin = sl.linear * float(p.S.sum())
    assert 0.5 * r @ r + lin == pytest.approx(tr.cost(z), rel=1e-12)  # r is the objective's
    free = np.setdiff1d(np.arange(tr.nz), L.ix[0])
    slack_lin = np.zeros(tr.nz)
    slack_lin[L.is_.ravel()] = sl.linear
    g = J.T @ r + slack_lin
    np.testing.assert_allclose(qp.c[free], g[free], rtol=0, atol=1e-6 * (1 + np.abs(g).max()))
    rng = np.random.default_rng(5)
    h = 1e-5
    for _ in range(4):
        d = np.zeros(tr.nz)
        d[free] = rng.standard_normal(len(free))
        fd = (tr.cost(z + h * d) - tr.cost(z - h * d)) / (2 * h)
        assert qp.c @ d == pytest.approx(fd, rel=1e-6)
    P = qp.P.toarray()[np.ix_(free, free)]
    GN = (J.T @ J)[np.ix_(free, free)]
    np.testing.assert_allclose(P, GN, rtol=0, atol=1e-6 * (1 + np.abs(GN).max()))
    c_f, F = tr.objective.factored(p)
    np.testing.assert_array_equal(c_f, qp.c)
    full = qp.P.toarray()
    for k in range(1, tr.N + 1):
        block = np.diag(tr.objective.Px_diag) + F[k].T @ F[k]
        np.testing.assert_allclose(full[np.ix_(L.ix[k], L.ix[k])], block, rtol=1e-12, atol=1e-12)
