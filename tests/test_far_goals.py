"""Goals far away, up to the edge of the range a run accepts (docs/design.md §Far goals and the
step of an update): robust mode keeps the bottle however far the goal is.

The failure these catch: with a far goal every policy update took the full SQP step. The
balancing rows are quadratic in the joint velocities, so a step that changes them a lot leaves
the linearisation that predicted it balanced; the iterates chattered at the jerk limit and the
bottle slid off (``upright sim --goal 5,0,0`` dropped it at 1.39 s). And the goal's pull, which
the penalised balancing rows are traded against, grew with the distance. Each update's step is
now halved until the L1 merit does not increase (``line_search``), and EE tracking is Huber
beyond ``tracking_saturation`` (both in the controller configuration).
"""

import numpy as np
import pytest

from upright_cli.arrangement import load_arrangement, resolve_arrangement
from upright_cli.balancing import KinematicState
from upright_cli.mpc import MPC, load_config
from upright_cli.robot import goal_from_offset, home_state, shared_robot
from upright_cli.sim import SimOptions, run_simulation
from upright_cli.sim.options import MAX_GOAL

#: the bottle's friction with the tray less its margin, what the objects really have (the
#: robust plan assumes none)
BOTTLE = load_arrangement(resolve_arrangement("bottle"))
MU_TRUE = BOTTLE.contacts[0].mu - BOTTLE.contacts[0].mu_margin


def _ideal_rollout(goal, duration: float, period: float = 0.01):
    """The robust bottle MPC updated every ``period`` [s] for ``duration`` [s] from the state its
    own plan reaches (perfect tracking: no physics, no guard); returns the friction coefficient
    the executed motion needs at each 1 ms (|tangential| / normal of the bottle's
    gravito-inertial force in the tray frame) and the wrench-cone rows' smallest value (tipping)."""
    robot = shared_robot()
    mpc = MPC(robot, BOTTLE, load_config(None), goal_from_offset(robot, goal, robot.home))
    x = home_state(robot, robot.home)
    mpc.warm_up(x)
    nq = robot.nq
    needed, cone = [], []
    for step in range(int(round(duration / period))):
        t = step * period
        assert mpc.update(t, x).success
        plan = mpc.plan_
        X = np.array([plan.state(t + s) for s in np.arange(0.0, period, 1e-3)])
        ee = robot.ee_kinematics(X[:, :nq], X[:, nq:2 * nq], X[:, 2 * nq:], derivatives=False)
        GI = mpc.bc.gravito_inertial(KinematicState(ee.C_we, ee.omega_e, ee.alpha_e, ee.a_e))
        needed.append(np.linalg.norm(GI[:, :2], axis=1) / GI[:, 2])
        cone.append((-GI @ mpc.problem.cone_facets.H.T).min())
        x = plan.state(t + period)
    return np.concatenate(needed), np.array(cone), mpc


@pytest.mark.parametrize("goal", [(5.0, 0.0, 0.0), (MAX_GOAL, 0.0, 0.0)])
def test_far_goal_motion_needs_no_more_friction_than_a_near_one(goal):
    """Planned motion alone, 1.5 s: toward the nominal goal it needs friction 0.028; the full
    steps toward 5 m needed 0.27 by 0.8 s and 0.5 at 0.9 s, more than the bottle's 0.234. Now
    both far goals need less than half of it and never tip."""
    needed, cone, mpc = _ideal_rollout(goal, 1.5)
    assert needed.max() < MU_TRUE / 2, f"needs friction {needed.max():.3f} at {np.argmax(needed) * 1e-3:.3f} s"
    assert cone.min() > -1e-3  # the tipping rows the plan assumes hold along the executed motion
    assert mpc.fallbacks == 0  # consecutive plans agree: daqp's warm-started rows stay right


@pytest.mark.parametrize("distance", [0.3, MAX_GOAL])  # inside the knee (quadratic) and far beyond it
def test_tracking_gradient_is_the_derivative_of_the_cost(distance):
    """The QP's gradient in the joint positions is the derivative (central differences) of the
    objective the merit evaluates, so the line search and the step agree on the Huber cost."""
    robot = shared_robot()
    cfg = load_config(None)
    assert 0.3 < cfg.tracking_saturation < MAX_GOAL
    mpc = MPC(robot, BOTTLE, cfg, goal_from_offset(robot, (distance, 0.0, 0.0), robot.home))
    z = mpc.initial_guess(home_state(robot, robot.home))  # every node at home, `distance` from the goal
    tr = mpc.problem
    c = tr.assemble(tr.point(z, 0.0), home_state(robot, robot.home)).c
    for i in tr.layout.ix[3][: robot.nq]:  # node 3's joint positions
        dz = np.zeros_like(z)
        dz[i] = 1e-6
        fd = (mpc.cost(z + dz) - mpc.cost(z - dz)) / 2e-6
        assert fd == pytest.approx(c[i], rel=1e-5, abs=1e-8)


@pytest.mark.parametrize("goal", [(5.0, 0.0, 0.0), (MAX_GOAL, MAX_GOAL, 0.0)])
def test_robust_mode_keeps_the_bottle_toward_a_far_goal(tmp_path, goal):
    """Closed loop, 2 s. Full steps dropped the bottle toward 5 m (at 1.4 s); with the line
    search but the quadratic cost, toward the range's corner QPs turned infeasible at 0.77 s
    and the bottle slid 27 mm (and toward -5 m the arm swung round and dropped it: the slow
    test below)."""
    s = run_simulation(SimOptions(arrangement="bottle", mode="robust", goal=goal, duration=2.0, out=str(tmp_path)))
    assert s.dropped == [] and s.failed_updates == 0
    assert s.max_error_m["bottle"] < 1e-3  # the nominal run's is 0.01 mm
    assert s.fallback_updates == 0


def test_fallback_updates_are_a_warning(tmp_path, monkeypatch):
    """Updates piqp solved after daqp failed are not failed updates, but the summary says so.

    daqp is made to fail for real: the active-set solver is allowed no re-solve, so an update
    whose first screened solve leaves a row of the QP broken is a daqp failure (the first one,
    started cold, does). Toward 5 m with full steps daqp used to fail of itself within 0.3 s,
    but only on some CPUs: on an AMD EPYC host it did not, and the test tested nothing."""
    from upright_cli.mpc.solvers.daqp import ActiveSetSolver

    built = ActiveSetSolver.__init__

    def no_resolves(self, *args, **kwargs):
        built(self, *args, **kwargs)
        self.max_resolves = self.cold_resolves = 0

    monkeypatch.setattr(ActiveSetSolver, "__init__", no_resolves)
    s = run_simulation(SimOptions(arrangement="bottle", mode="robust", goal=(5.0, 0.0, 0.0), duration=0.3,
                                  out=str(tmp_path)))
    assert s.fallback_updates >= 1 and s.failed_updates == 0
    assert s.dropped == []
    assert any(w.startswith(f"{s.fallback_updates} of {s.updates} policy updates were solved by the fallback solver "
                            "piqp after daqp failed") for w in s.warnings), s.warnings


@pytest.mark.slow
@pytest.mark.parametrize("goal", [(5.0, 0.0, 0.0), (-5.0, 0.0, 0.0), (MAX_GOAL, 0.0, 0.0), (MAX_GOAL, MAX_GOAL, 0.0),
                                  (-MAX_GOAL, -MAX_GOAL, -MAX_GOAL)])
def test_robust_mode_keeps_the_bottle_for_ten_seconds_toward_a_far_goal(tmp_path, goal):
    s = run_simulation(SimOptions(arrangement="bottle", mode="robust", goal=goal, duration=10.0, out=str(tmp_path)))
    assert s.dropped == [] and s.failed_updates == 0
    assert s.max_error_m["bottle"] < 1e-3
    if max(abs(g) for g in goal) == 5.0:  # reachable: it gets there
        assert s.goal_distance_m < 1e-3


def test_the_line_search_begins_only_for_a_goal_beyond_the_knee(tmp_path):
    """``line_search: far`` (the default): toward a goal of the paper's (2.24 m away, inside the
    2.25 m knee) every update is the plain full step, bit for bit what ``line_search: false``
    gives and with no merit evaluated; toward 5 m the search runs from the first update on."""
    from upright_cli.log import read_run

    full = tmp_path / "full_steps.yaml"
    full.write_text("line_search: false\n")
    runs = {}
    for name, goal, cfg in (("far", (-2.0, 1.0, 0.0), None), ("off", (-2.0, 1.0, 0.0), str(full)),
                            ("five", (5.0, 0.0, 0.0), None)):
        s = run_simulation(SimOptions(goal=goal, duration=0.5, config_path=cfg, out=str(tmp_path), name=name))
        runs[name] = s, read_run(s.log, topics=("/mpc/stats",)).frame("/mpc/stats")
    assert runs["far"][0].max_error_m == runs["off"][0].max_error_m
    assert runs["far"][0].goal_distance_m == runs["off"][0].goal_distance_m
    assert (runs["far"][1]["line_search_ms"] == 0).all() and (runs["off"][1]["line_search_ms"] == 0).all()
    assert (runs["five"][1]["line_search_ms"] > 0).all()
