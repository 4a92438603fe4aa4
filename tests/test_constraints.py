"""Constraint blocks: one generic finite-difference check of every block's Jacobians (state and
forces), in every problem that builds it, and the layout they are placed by."""

from pathlib import Path

import numpy as np
import pytest

from upright_cli.arrangement import load_arrangement
from upright_cli.mpc import MPC, load_config
from upright_cli.mpc.constraints import (AlignedNormal, BalancingEquality, Block, ForceFreeBand, FrictionPyramid,
                                         ObstacleClearance, SelfCollision, TrayAboveGround, WrenchCone, build_layout)
from upright_cli.robot import goal_from_offset, home_state, shared_robot
from upright_cli.scenario import load_scenario

NQ = 9  # the default robot's joints (the paper's: base x, y, yaw and the UR10's six)
NX, NU = 3 * NQ, NQ

ROOT = Path(__file__).resolve().parent.parent

#: (arrangement, mode, configuration changes, scenario): between them, every block class.
PROBLEMS = [
    ("bottle", "robust", {}, None),                                          # wrench cone, ground, self-collision
    ("arch", "full", {"balancing": "forces", "slack": {"equalities": "exact"}}, None),  # forces, pyramids, band
    ("arch", "robust", {"balancing": "forces", "slack": {"equalities": "exact"}}, None),  # scalar forces, band
    ("arch", "full", {}, None),                                              # wrench cone with loop wrenches
    ("bottle", "aligned", {}, None),
    ("cups", "upward", {}, None),
    ("bottle", "robust", {}, "static"),                                      # static obstacles
    ("bottle", "robust", {}, "throw_front"),                                 # a ball predicted at each node
    ("bottle", "robust", {"projectile": {"constraint": "path"}}, "throw_side"),  # nearest point of its flight
    ("cups", "full", {"balancing": "forces"}, None, "panda"),               # 7 joints, no base
    ("arch", "robust", {}, "static", "ur10"),                                # 6 joints, a pedestal
]


def _mpc(arrangement, mode, changes, scenario, robot=None):
    robot = shared_robot(robot)
    cfg = load_config(mode=mode)
    d = cfg.model_dump()
    for k, v in changes.items():
        d[k] = {**d[k], **v} if isinstance(v, dict) else v
    cfg = type(cfg).model_validate(d)
    obstacles, q_home = (), robot.home.copy()
    if scenario:
        sc = load_scenario(ROOT / "scenarios" / f"{scenario}.yaml")
        obstacles, q_home = sc.controller_obstacles(cfg.projectile.constraint), sc.start(robot)
    arr = load_arrangement(ROOT / "arrangements" / f"{arrangement}.yaml")
    return MPC(robot, arr, cfg, goal_from_offset(robot, (-2.0, 1.0, 0.0), q_home), obstacles), home_state(robot, q_home)


@pytest.fixture(scope="module", params=PROBLEMS, ids=lambda p: "-".join(str(x) for x in (p[0], p[1], *p[3:]) if x))
def problem(request):
    return _mpc(*request.param)


#: The update time of the perturbed points [s]: obstacles predicted from a time in flight.
T_FLIGHT = 0.3


def _perturbed(mpc, x0, seed):
    """A point away from rest: moving, accelerating, with forces and positive slacks."""
    rng = np.random.default_rng(seed)
    tr = mpc.problem
    z = mpc.initial_guess(x0) + 0.05 * rng.standard_normal(tr.nz)
    X, U, XI, S = tr.unpack(z)
    X[:, tr.nq :] *= 10  # velocities and accelerations of ~0.5: every term of the chain rule matters
    return tr.pack(X, U, XI, np.abs(S))


def test_every_block_jacobian_matches_central_differences(problem):
    """For each block: dg/dx (or dg/dq) and dg/dxi against central differences of g, every node
    at once (a node's rows depend on that node's variables alone)."""
    mpc, x0 = problem
    z = _perturbed(mpc, x0, seed=1)
    mpc = mpc.problem  # the transcription's blocks and points
    p = mpc.point(z, T_FLIGHT)
    X, U, XI, S = mpc.unpack(z)
    h = 1e-6
    for b in mpc.blocks:
        nodes = mpc.layout.nodes(b)

        def value(X_, XI_):
            return b.value(mpc.point(mpc.pack(X_, U, XI_, S), T_FLIGHT, derivatives=False))[nodes]

        if b.state:
            J = b.state_jacobian(p)[nodes]
            assert J.shape == (len(nodes), b.rows, b.state_columns(mpc.nq))
            fd = np.empty_like(J)
            for j in range(b.state_columns(mpc.nq)):
                E = np.zeros_like(X)
                E[:, j] = h
                fd[:, :, j] = (value(X + E, XI) - value(X - E, XI)) / (2 * h)
            np.testing.assert_allclose(J, fd, atol=1e-6 * (1 + np.abs(fd).max()), err_msg=repr(b))
        if b.force_jacobian is not None:
            fd = np.stack([(value(X, XI + h * e) - value(X, XI - h * e)) / (2 * h) for e in np.eye(mpc.nf)], axis=-1)
            np.testing.assert_allclose(np.broadcast_to(b.force_jacobian, fd.shape), fd, atol=1e-7, err_msg=repr(b))
        elif mpc.nf:  # a block that says it has no force columns must not depend on the forces
            np.testing.assert_allclose(value(X, XI + 0.1), value(X, XI), rtol=0, atol=1e-12, err_msg=repr(b))


def test_problems_cover_every_block_class():
    seen = {type(b) for p in PROBLEMS for b in _mpc(*p)[0].problem.blocks}
    assert seen == {AlignedNormal, BalancingEquality, ForceFreeBand, FrictionPyramid, ObstacleClearance,
                    SelfCollision, TrayAboveGround, WrenchCone}
    assert all(issubclass(c, Block) for c in seen)


def test_qp_rows_are_the_blocks_values(problem):
    """The assembled QP at a point: each block's rows hold −g (equalities, in b) or −(g + s)
    (inequalities, in h; a band's second half −(−g + s)); its state columns hold dg/dx."""
    mpc, x0 = problem
    z = _perturbed(mpc, x0, seed=2)
    mpc = mpc.problem
    p = mpc.point(z, T_FLIGHT)
    qp = mpc.assemble(p, x0)
    L, S = mpc.layout, p.S
    A, G = qp.A.toarray(), qp.G.toarray()
    for i, b in enumerate(mpc.blocks):
        k = mpc.N - 1
        rows = L.rows[i][k] + np.arange(b.rows)
        g = b.value(p)[k]
        s = S[k, L.slacks[i]] if L.slacks[i] is not None else 0.0
        M, rhs = (A, qp.b) if b.kind == "equality" else (G, qp.h)
        np.testing.assert_allclose(rhs[rows], -(g + (0 if b.kind == "equality" else s)), rtol=1e-12, atol=1e-12)
        if b.kind == "band":
            np.testing.assert_allclose(qp.h[rows + b.rows], -(-g + s), rtol=1e-12, atol=1e-12)
        if b.state:
            cols = L.xo[k] + np.arange(b.state_columns(mpc.nq))
            np.testing.assert_allclose(M[np.ix_(rows, cols)], b.state_jacobian(p)[k], rtol=1e-12, atol=1e-12)


class _Rows(Block):
    def __init__(self, kind, rows, first_node=1, slack=None):
        self.kind, self.rows, self.first_node, self.slack = kind, rows, first_node, slack


def test_layout_places_rows_and_slacks_by_node_and_block_order():
    N, nf = 3, 2
    blocks = [_Rows("inequality", 2, 0, "balancing"), _Rows("equality", 3), _Rows("band", 1, 1, "balancing"),
              _Rows("inequality", 4, 1, "collision")]
    L = build_layout(N, NQ, nf, blocks, "node")
    assert (L.ns, L.n_sbal) == (2, 1)
    assert L.slacks == (slice(0, 1), None, slice(0, 1), slice(1, 2))
    stage = NX + NU + nf + 2
    assert L.nz == N * stage + NX + nf + 2 and list(L.xo) == [0, stage, 2 * stage, 3 * stage]
    # equalities: x0 (27), then [eq block (k ≥ 1), dynamics k -> k+1] per node
    assert list(L.rows[1]) == [-1, NX + NX, NX + NX + 3 + NX, NX + 2 * (NX + 3) + NX]
    assert list(L.row_dyn) == [NX, NX + NX + 3, NX + 2 * (NX + 3)] and L.m_eq == NX + 3 * NX + 3 * 3
    # inequalities: node 0 has the first block alone; then 2 + 2 x 1 + 4 = 8 rows per node
    assert list(L.rows[0]) == [0, 2, 10, 18] and list(L.rows[2]) == [-1, 4, 12, 20]
    assert list(L.rows[3]) == [-1, 6, 14, 22] and L.m_in == 26
    row = build_layout(N, NQ, nf, blocks, "row")
    assert row.slacks == (slice(0, 2), None, slice(2, 3), slice(3, 4)) and row.ns == 4
