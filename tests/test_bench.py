"""`bench`: a scenario's balls are handed to the controller exactly as a perfect estimator
would, and --compare / --scenario reach the JSON output."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from upright_cli.arrangement import load_arrangement
from upright_cli.bench import _see_balls
from upright_cli.cli import main
from upright_cli.mpc import MPC, load_config
from upright_cli.obstacles import FORGET_BELOW, Projectile
from upright_cli.robot import goal_from_offset, shared_robot
from upright_cli.scenario import load_scenario
from upright_cli.vocabulary import GRAVITY_W


def test_a_ball_is_known_exactly_from_visible_until_it_falls():
    robot = shared_robot()
    sc = load_scenario("scenarios/throw_front.yaml")
    q0 = sc.start(robot)
    th = sc.throws(goal_from_offset(robot, (0.0, 0.0, 0.0), q0), np.random.default_rng(0))[0]
    mpc = MPC(robot, load_arrangement("bottle"), load_config(None, mode="robust"), goal_from_offset(robot, (0, 0, 0), q0),
              sc.controller_obstacles())
    ball = next(o for o in mpc.obstacles if isinstance(o, Projectile))
    ts = np.arange(0.0, 3.0, 0.01)
    z = [(th.r0_w + th.v0_w * (t - th.spec.launch_time) + 0.5 * GRAVITY_W * (t - th.spec.launch_time) ** 2)[2]
         for t in ts]
    seen = []
    for t in ts:
        _see_balls(mpc, (th,), t)
        seen.append(ball.estimate is not None)
        if ball.estimate is not None:
            h = t - th.spec.launch_time
            np.testing.assert_allclose(ball.estimate[1], th.r0_w + th.v0_w * h + 0.5 * GRAVITY_W * h * h, atol=1e-12)
            np.testing.assert_allclose(ball.estimate[2], th.v0_w + GRAVITY_W * h, atol=1e-12)
    first = seen.index(True)
    last = len(seen) - 1 - seen[::-1].index(True)
    assert 0 < first and z[first - 1] < th.spec.visible_above <= z[first]  # seen once it rises high enough
    assert all(seen[first : last + 1])  # and from then on, until
    assert last + 1 < len(z) and z[last] >= FORGET_BELOW > z[last + 1]  # it falls low again


@pytest.mark.parametrize("scenario", ["scenarios/throw_front.yaml", "scenarios/sudden.yaml"])
def test_bench_times_a_scenario_with_a_second_solver(scenario):
    r = CliRunner().invoke(main, ["bench", "-a", "bottle", "-c", "robust", "--solver", "auto", "--compare", "piqp",
                                  "--scenario", scenario, "--updates", "80", "--goal", "0,0,0", "--json"])
    assert r.exit_code == 0, r.output
    row = json.loads(r.output[r.output.index("["):])[0]
    assert row["updates"] == 80 and row["failures"] == 0 and row["compare"]["failures"] == 0
    assert row["total_ms"]["max"] >= row["total_ms"]["p95"] >= row["total_ms"]["median"] > 0


def test_bench_refuses_a_bad_scenario_in_one_line(tmp_path):
    bad = tmp_path / "s.yaml"
    bad.write_text("obstacles: [{radius: -1}]\n")
    r = CliRunner().invoke(main, ["bench", "-a", "bottle", "-c", "robust", "--scenario", str(bad), "--updates", "10"])
    lines = r.output.strip().splitlines()
    assert r.exit_code == 2 and len(lines) == 1 and lines[0].startswith("Error: ") and str(bad) in lines[0]


def test_bench_times_the_eliminated_forces_against_the_force_variables():
    """--compare-balancing forces: the second controller keeps the paper's force variables (a
    stack now has none by default, DR6); without --compare it is a one-line error."""
    r = CliRunner().invoke(main, ["bench", "-a", "dice", "-c", "robust", "--updates", "12", "--compare", "piqp",
                                  "--compare-balancing", "forces", "--json"])
    assert r.exit_code == 0, r.output
    (row,) = json.loads(r.stdout)
    assert (row["balancing"], row["solver"]) == ("cone", "daqp")
    assert (row["compare"]["balancing"], row["compare"]["solver"]) == ("forces", "piqp")
    assert row["failures"] == 0 and row["compare"]["failures"] == 0
    r = CliRunner().invoke(main, ["bench", "-a", "dice", "--compare-balancing", "forces"])
    assert r.exit_code == 2 and "give --compare too" in r.output


def test_a_comparison_hands_both_controllers_the_same_updates(monkeypatch):
    """Two identical controllers compared: the second replays the first's times, states and task
    references block by block, so every update's cost agrees to the bit, and the schedule (blocks
    of 20, or alternating every update) changes no result, only the timing."""
    from upright_cli import bench

    def costs(block):
        monkeypatch.setattr(bench, "BLOCK", block)
        r = bench.bench_case("bottle", "robust", solver="auto", compare="auto", updates=45, task="tasks/line.yaml")
        return r.costs, r.compare.costs

    a, b = costs(20)  # two full blocks and a part
    assert len(a) == 45 and np.all(np.isfinite(a))
    assert np.ptp(a) > 1e-3 * np.abs(a).max()  # the plan moves along the path: the costs differ
    np.testing.assert_array_equal(a, b)
    a1, b1 = costs(1)
    np.testing.assert_array_equal(a1, a)
    np.testing.assert_array_equal(b1, b)
