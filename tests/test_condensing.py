"""The condensed QP and the active-set backend: the condensed QP built from the blocks equals
the sparse QP condensed by brute force (z = T w + d), daqp's plan is the sparse QP's optimum,
and a daqp failure falls back to piqp without losing the update."""

import dataclasses
import json

import numpy as np
import pytest
from click.testing import CliRunner
from scipy import sparse

from upright_cli.arrangement import load_arrangement
from upright_cli.mpc import MPC, load_config
from upright_cli.mpc.condensing import CondensedQP, Condenser
from upright_cli.mpc.controller import Plan
from upright_cli.mpc.qp import QP
from upright_cli.mpc.solvers import PiqpSolver
from upright_cli.robot import goal_from_offset, home_state, shared_robot

class Condensation:
    """The brute-force reference: the states of a sparse QP eliminated with an explicit
    T (nz, nw) built by the dynamics recursion, H = Tᵀ P T, C = [A_eq; G; bounds] T.

    layout: the :class:`~.constraints.layout.Layout`; A (nx, nx), B (nx, nu): the dynamics.
    Rows of C, in order: the equality rows after the dynamics, the inequality rows, then the
    bounds (every variable with a finite bound on either side, in z's order)."""

    def __init__(self, layout, A: np.ndarray, B: np.ndarray):
        L = layout
        self.L, self.A = L, A
        N, nx = L.N, A.shape[0]
        self.nx = nx
        self.ix = L.ix  # (N+1, nx)
        is_state = np.zeros(L.nz, bool)
        is_state[L.ix.ravel()] = True
        self.free = np.flatnonzero(~is_state)  # w's entries in z
        self.nw = len(self.free)
        col = np.full(L.nz, -1)
        col[self.free] = np.arange(self.nw)
        # dX_k = Γ_k w: Γ_0 = 0, Γ_{k+1} = A Γ_k + B E_k, E_k selecting u_k's columns of w
        G = np.zeros((N + 1, nx, self.nw))
        for k in range(N):
            G[k + 1] = A @ G[k]
            G[k + 1][:, col[L.iu[k]]] += B
        T = np.zeros((L.nz, self.nw))
        T[self.free, np.arange(self.nw)] = 1.0
        T[L.ix.ravel()] = G.reshape(-1, self.nw)
        self.T = sparse.csr_matrix(T)
        self.TT = self.T.T.tocsr()
        self._dyn_rows = np.r_[np.arange(nx), (L.row_dyn[:, None] + np.arange(nx)).ravel()]
        rest = np.ones(L.m_eq, bool)
        rest[self._dyn_rows] = False
        self.eq_rows = np.flatnonzero(rest)

    def offset(self, b: np.ndarray) -> np.ndarray:
        """d (nz,): the states the initial-state and dynamics rows of b give with w = 0."""
        L, A, nx = self.L, self.A, self.nx
        d = np.zeros(L.nz)
        x = b[:nx].copy()
        d[self.ix[0]] = x
        for k in range(L.N):
            x = A @ x + b[L.row_dyn[k] : L.row_dyn[k] + nx]
            d[self.ix[k + 1]] = x
        return d

    def condense(self, qp: QP) -> CondensedQP:
        """The condensed form of a QP of this layout."""
        d = self.offset(qp.b)
        T, TT = self.T, self.TT
        PT = qp.P @ T
        H = (TT @ PT).toarray()
        H = 0.5 * (H + H.T)
        f = TT @ (qp.P @ d + qp.c)
        Ae = qp.A[self.eq_rows]
        be = qp.b[self.eq_rows] - Ae @ d
        Ce = (Ae @ T).toarray()
        Ci = (qp.G @ T).toarray()
        hi_ = qp.h - qp.G @ d
        bounded = np.flatnonzero(np.isfinite(qp.lb) | np.isfinite(qp.ub))
        Cb = T[bounded].toarray()
        C = np.vstack([Ce, Ci, Cb])
        lo = np.concatenate([be, hi_, qp.lb[bounded] - d[bounded]])
        hi = np.concatenate([be, np.full(len(hi_), np.inf), qp.ub[bounded] - d[bounded]])
        eq = np.zeros(len(lo), bool)
        eq[: len(be)] = True
        return CondensedQP((H,), f, C, lo, hi, eq, d)

    def expand(self, w: np.ndarray, d: np.ndarray) -> np.ndarray:
        """z = T w + d."""
        return self.T @ w + d


CASES = [("bottle", "robust", None), ("cups", "full", None), ("arch", "full", None), ("arch", "robust", None),
         ("cups", "full", "panda")]


def _rolled(arrangement, mode, robot=None, solver=None, updates=3):
    """An MPC a few updates into a rollout from home, and the state it is at."""
    robot = shared_robot(robot)
    mpc = MPC(robot, load_arrangement(arrangement), load_config(None, mode=mode, solver=solver),
              goal_from_offset(robot, (0.3, 0.2, 0.0) if robot.name != "thing" else (2.0, 0.0, -0.25)))
    x = home_state(robot)
    mpc.warm_up(x)
    for i in range(updates):
        mpc.update(0.01 * i, x)
        x = mpc.plan_.state(0.01 * (i + 1))
    return mpc, x


@pytest.mark.parametrize("arrangement, mode, robot", CASES)
def test_the_condensed_qp_is_the_sparse_qp_with_the_states_eliminated(arrangement, mode, robot):
    mpc, x = _rolled(arrangement, mode, robot)
    t = 0.03
    z = mpc.shifted(mpc.plan_, t)
    x = x + 1e-3  # a measurement off the plan: the initial-state rows matter
    p = mpc.problem.point(z, t)
    qp = mpc.problem.assemble(p, x)
    brute = Condensation(mpc.problem.layout, mpc.problem.A, mpc.problem.B)
    ref = brute.condense(qp)
    cd = Condenser(mpc.problem)
    cq, const = cd.assemble(p, x)
    perm = np.searchsorted(brute.free, cd.free)  # the two order w differently
    ref = dataclasses.replace(ref, H_blocks=(ref.H[np.ix_(perm, perm)],), f=ref.f[perm], C=ref.C[:, perm])
    scale = 1.0 + np.abs(ref.H).max()
    np.testing.assert_allclose(cq.H, ref.H, rtol=0, atol=1e-12 * scale)
    assert np.array_equal(cq.H_blocks[0], cq.H_blocks[0].T)  # the jerks' block symmetric to the bit
    np.testing.assert_allclose(cq.f, ref.f, rtol=0, atol=1e-12 * (1 + np.abs(ref.f).max()))
    m = cd.m_eq + cd.m_in  # the equality and inequality rows are numbered alike in both
    C = cq.C.dense()
    np.testing.assert_allclose(C[:m], ref.C[:m], rtol=0, atol=1e-12)
    np.testing.assert_allclose(cq.lo[:m], ref.lo[:m], rtol=0, atol=1e-12)
    np.testing.assert_allclose(cq.d, ref.d, rtol=0, atol=1e-12 * (1 + np.abs(ref.d).max()))  # a sum of powers vs the recursion
    # any w: the full QP's objective and rows at z = T w + d are the condensed ones
    w = np.random.default_rng(1).standard_normal(cd.nw) * 0.01
    zw = cd.expand(w, cq.d)
    np.testing.assert_allclose(zw, brute.expand(w[np.argsort(perm)], cq.d), rtol=0, atol=1e-15)
    assert abs(qp.objective(zw) - (0.5 * w @ cq.H @ w + cq.f @ w + const)) <= 1e-10 * (1 + abs(qp.objective(zw)))
    full = np.r_[(qp.A @ zw - qp.b)[cd.eq_rows], qp.G @ zw - qp.h]
    np.testing.assert_allclose(C[:m] @ w - cq.lo[:m], full, rtol=0, atol=1e-12)
    # the structured product and a few rows taken alone are the dense matrix's
    np.testing.assert_allclose(cq.C.dot(w), C @ w, rtol=0, atol=1e-13 * (1 + np.abs(C).max()))
    some = np.sort(np.random.default_rng(2).choice(len(C), 25, replace=False))
    np.testing.assert_array_equal(cq.C.take(some), C[some])
    # H is block diagonal: the jerks meet nothing else in the objective (the reference's H is whole)
    assert len(cq.H_blocks[0]) == cd.nu and not np.any(ref.H[: cd.nu, cd.nu :])
    # the bound rows: every state of nodes 1…N, then the jerks and slacks, as lb ≤ z ≤ ub
    Cw = C[m:] @ w
    L = mpc.problem.layout
    bz = np.r_[zw[L.ix[1:]].ravel() - cq.d[L.ix[1:]].ravel(), zw[L.iu].ravel(), zw[L.is_].ravel()]
    np.testing.assert_allclose(Cw, bz, rtol=0, atol=1e-14)
    lb = np.r_[qp.lb[L.ix[1:]].ravel() - cq.d[L.ix[1:]].ravel(), qp.lb[L.iu].ravel(), qp.lb[L.is_].ravel()]
    np.testing.assert_allclose(cq.lo[m:], lb, rtol=0, atol=1e-12)


@pytest.mark.parametrize("arrangement, mode", [("bottle", "robust"), ("cups", "full"), ("arch", "robust"), ("arch", "full")])
def test_daqp_gives_the_sparse_qps_optimum_over_a_rollout(arrangement, mode):
    """30 closed-loop updates: each daqp step within 1e-6 (relative) of piqp solving the same
    sparse QP to 1e-11, and its objective no worse than piqp's at the controller's tolerance."""
    mpc, x = _rolled(arrangement, mode, solver="daqp", updates=1)
    ref_solver = PiqpSolver(1e-11, "sparse_ldlt", max_iter=500)
    worst = 0.0
    for i in range(1, 31):
        t = 0.01 * i
        z = mpc.shifted(mpc.plan_, t)
        p, problem, sol, _ = mpc._sqp_step(z, x, t)
        assert sol.success and not sol.fallback, sol.status
        qp = mpc.problem.assemble(p, x)
        ref = ref_solver.solve(qp)
        assert ref.success
        X1, U1, _, S1 = mpc.unpack(sol.x)
        X2, U2, _, S2 = mpc.unpack(ref.x)
        worst = max(worst, np.abs(X1 - X2).max(), np.abs(U1 - U2).max() / (1 + np.abs(U2).max()), np.abs(S1 - S2).max())
        assert qp.objective(sol.x) <= qp.objective(ref.x) + 1e-8 * (1 + abs(qp.objective(ref.x)))
        assert qp.violation(sol.x) <= 1e-8
        zn = z + sol.x
        X, U, XI, S = mpc.unpack(zn)
        mpc.adopt(Plan(t, mpc.dt, X, U, XI, S))
        x = mpc.plan_.state(t + 0.01)
    assert worst <= 1e-6, worst


def test_a_daqp_failure_falls_back_to_piqp_and_is_counted():
    mpc, x = _rolled("cups", "full", solver="daqp", updates=1)
    mpc.backend.active_set.max_resolves = mpc.backend.active_set.cold_resolves = 0
    mpc.backend.active_set.reset()  # cold, and no re-solve allowed: the first screened solve breaks rows
    r = mpc.update(0.01, x)
    assert r.success and r.fallback and "fallback" in r.status and mpc.fallbacks == 1
    assert r.resolves == 0


def test_rows_close_to_their_bound_join_the_working_set():
    """The wedge's robust rollout, 60 updates from home: keeping the rows that were within 1e-3 of
    a bound in the previous solution halves the re-solves at least (rows that become active next
    are mostly those), and the cold warm-up solve, allowed its own re-solves, leaves update 0
    nothing to fall back for. Counts, not times: the same on any machine."""
    counts = {}
    for near in (0.0, 1e-3):
        mpc, x = _rolled("wedge", "robust", solver="daqp", updates=0)
        mpc.backend.active_set.near = near
        res = []
        for i in range(60):
            r = mpc.update(0.01 * i, x)
            assert r.success and not r.fallback, (i, r.status)
            res.append(r.resolves)
            x = mpc.plan_.state(0.01 * (i + 1))
        counts[near] = sum(res)
    assert counts[1e-3] <= 0.5 * counts[0.0] and counts[0.0] >= 10, counts


def test_bench_compare_reports_both_solvers_and_their_ratio():
    from upright_cli.cli import main

    res = CliRunner().invoke(main, ["bench", "-a", "bottle", "-c", "robust", "--solver", "daqp", "--compare", "piqp",
                                    "--updates", "12", "--json"])
    assert res.exit_code == 0, res.output
    row = json.loads(res.output[res.output.index("["):])[0]
    assert row["solver"] == "daqp" and row["compare"]["solver"] == "piqp" and row["failures"] == 0
    c = row["compare"]
    assert set(c["total_ms"]) == {"median", "p95", "max"}
    assert c["ratio"] == pytest.approx(row["total_ms"]["median"] / c["total_ms"]["median"])
    assert row["fallbacks"] == 0 and row["resolves"]["max"] <= 3


@pytest.mark.parametrize("arrangement, mode, balancing, chosen, nf", [
    ("bottle", "robust", "auto", "daqp", 0), ("cups", "full", "auto", "daqp", 0), ("arch", "none", "auto", "daqp", 0),
    ("arch", "robust", "auto", "daqp", 3), ("arch", "full", "auto", "daqp", 6),  # loop wrenches, not forces
    ("arch", "full", "forces", "piqp", 48), ("dice", "robust", "forces", "piqp", 8)])
def test_auto_condenses_only_qps_without_contact_forces(arrangement, mode, balancing, chosen, nf):
    robot = shared_robot()
    mpc = MPC(robot, load_arrangement(arrangement), load_config(None, mode=mode, solver="auto", balancing=balancing),
              goal_from_offset(robot, (2.0, 0.0, -0.25)))
    assert mpc.solver_name == chosen and (mpc.condenser is not None) == (chosen == "daqp")
    assert mpc.nf == nf and mpc.problem.forces == (chosen == "piqp")


def test_both_rows_of_a_band_are_screened_together():
    """Upward mode's band |g| ≤ s: a step that moves g across zero trades one row for the
    other; with the pair screened together no update needs the fallback."""
    mpc, x = _rolled("bottle", "upward", solver="daqp", updates=1)
    cq, _ = mpc.condenser.assemble(mpc.problem.point(mpc.shifted(mpc.plan_, 0.01), 0.01), x)
    pairs = np.flatnonzero(cq.partner >= 0)
    assert len(pairs) and np.array_equal(cq.partner[cq.partner[pairs]], pairs)
    # the halves' jerk columns are opposite (g and −g), their slack columns alike (+s)
    C = cq.C.dense()
    np.testing.assert_allclose(C[pairs, : mpc.condenser.nu], -C[cq.partner[pairs], : mpc.condenser.nu])
    for i in range(1, 40):
        r = mpc.update(0.01 * i, x)
        assert r.success and not r.fallback, r.status
        x = mpc.plan_.state(0.01 * (i + 1))


def test_the_slacks_bounds_are_daqps_simple_bounds():
    """The slacks' block of H is diagonal, so each bound ``s ≥ 0`` is a bound of one entry of
    v = R w + u, scaled by R_jj = √H_jj: daqp takes those rows as simple bounds, never as dense
    rows. The robust dice's slacks sit at zero, so they are most of its active set; solved so or
    with every row dense, the step is the same, and so is the active set that warm-starts the next."""
    from upright_cli.mpc.solvers.daqp import ActiveSetSolver, _BlockCholesky

    mpc, x = _rolled("dice", "robust", solver="daqp", updates=2)
    cd = mpc.condenser
    cq, _ = cd.assemble(mpc.problem.point(mpc.shifted(mpc.plan_, 0.02), 0.02), x)
    solver = ActiveSetSolver()
    srows, svars, perm, simple, scale = solver._simple_bounds(cq, _BlockCholesky(cq.H_blocks))
    slacks = np.flatnonzero(np.isin(cd.free, mpc.problem.layout.is_))
    assert len(slacks) and np.array_equal(np.sort(svars), slacks)
    np.testing.assert_array_equal(cq.C.take(np.sort(srows)), np.eye(cd.nw)[np.sort(svars)])
    np.testing.assert_allclose(scale, np.sqrt(np.diag(cq.H)[svars]), rtol=1e-15)
    assert np.array_equal(perm[: len(svars)], svars) and np.array_equal(np.sort(perm), np.arange(cd.nw))
    assert simple.sum() == len(srows) and simple[srows].all()

    dense = ActiveSetSolver()  # every row through C R⁻¹: no entry is taken as simple
    nothing = np.zeros(0, int)
    dense._simple_bounds = lambda q, R: (nothing, nothing, np.arange(q.C.shape[1]), np.zeros(q.C.shape[0], bool), np.zeros(0))
    a, b = solver.solve(cq), dense.solve(cq)
    assert a.status == b.status == "solved"
    np.testing.assert_allclose(a.w, b.w, rtol=0, atol=1e-9 * (1 + np.abs(b.w).max()))
    assert np.array_equal(solver._sense != 0, dense._sense != 0) and (solver._sense[srows] != 0).any()
