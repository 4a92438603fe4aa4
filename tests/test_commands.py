"""The robot's commands (upright_cli.sim.commands): the plan's jerk integrated exactly, the
commands held inside the robot's limits, and a robot whose plan has run out braked to rest."""

import numpy as np
import pytest

from upright_cli.mpc.model import integrate
from upright_cli.robot import shared_robot
from upright_cli.sim.commands import Commands

H = 1e-3  # physics step [s]


@pytest.fixture(scope="module", params=["thing", "panda"])
def robot(request):
    return shared_robot(None if request.param == "thing" else request.param)


def test_inside_the_limits_the_commands_are_the_exact_integral_of_the_jerk(robot):
    """A jerk held for 200 steps: the commands equal the triple integrator's closed form."""
    lim = robot.limits
    c = Commands(robot.home, lim, H)
    u = 0.2 * lim.j_max * np.where(np.arange(robot.nq) % 2, 1.0, -1.0)  # stays well inside every limit
    for _ in range(200):
        _, limited = c.step(u)
        assert not limited
    x = integrate(np.r_[robot.home, np.zeros(2 * robot.nq)], u, 200 * H)
    np.testing.assert_allclose(np.r_[c.q, c.v, c.a], x, rtol=1e-12, atol=1e-12)
    assert c.limited_steps == 0 and c.braking_steps == 0


def test_no_jerk_can_push_a_command_past_a_limit(robot):
    """Random jerks of 30 times the limit for 3 s: every command stays inside its limit, a
    velocity held at its limit is not accelerated further, and the guard says when it acted."""
    lim = robot.limits
    rng = np.random.default_rng(0)
    c = Commands(robot.home, lim, H)
    held = 0
    for k in range(3000):
        u = 30 * lim.j_max * rng.choice([-1.0, 1.0], robot.nq) if k % 200 < 150 else 30 * lim.j_max
        _, limited = c.step(u)
        held += limited
        assert np.all(np.abs(c.v) <= lim.v_max) and np.all(np.abs(c.a) <= lim.a_max)
        assert np.all(c.q >= lim.q_min) and np.all(c.q <= lim.q_max)
        at_limit = np.abs(c.v) == lim.v_max
        assert np.all(c.a[at_limit] * c.v[at_limit] <= 0)
    assert held == c.limited_steps and held > 1000


def test_a_position_at_its_limit_stops_there():
    robot = shared_robot("panda")  # arm joints with position limits a few radians apart
    lim = robot.limits
    c = Commands(robot.home, lim, H)
    for _ in range(5000):  # full speed toward the upper limits
        c.step(lim.j_max)
    assert np.all(c.q == lim.q_max) and np.all(c.v == 0) and np.all(c.a == 0)


def test_braking_from_rest_gives_no_jerk(robot):
    c = Commands(robot.home, robot.limits, H)
    u, limited = c.step(None)
    assert np.all(u == 0) and not limited and np.all(c.q == robot.home) and c.braking_steps == 1


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_braking_brings_every_joint_to_rest_within_its_limits(robot, sign):
    """From every joint at its velocity limit and accelerating outward at its limit: at rest
    (|v| < 1e-6 v_max) within the bound the braking law gives, the jerk within its limit and
    the velocity never reversing by more than 1 % of its limit."""
    lim = robot.limits
    c = Commands(robot.home, lim, H)
    c.v, c.a = sign * lim.v_max, sign * lim.a_max
    tau_a = lim.a_max / lim.j_max
    tau_v = np.maximum(lim.v_max / lim.a_max, 4 * tau_a)
    # the saturations end within 2 tau_a + 2 v_max / a_max; then the cascade's slowest pole
    # (s² tau_a + s + 1/tau_v = 0, real since tau_v ≥ 4 tau_a) is at least 1/tau_v in magnitude:
    # 14 tau_v more take |v| below e^-14 < 1e-6 of where it was
    t_rest = float(np.max(2 * tau_a + 14 * tau_v + 2 * lim.v_max / lim.a_max))
    for _ in range(int(t_rest / H)):
        u, _ = c.step(None)
        assert np.all(np.abs(u) <= lim.j_max)
        assert np.all(sign * c.v >= -0.01 * lim.v_max)
    assert np.all(np.abs(c.v) < 1e-6 * lim.v_max) and np.all(np.abs(c.a) < 1e-5 * lim.a_max)
    assert c.braking_steps == int(t_rest / H)


def test_ahead_is_the_steps_taken_one_by_one(robot):
    """In closed form where no limit is met (to rounding), and through the guard, bit for
    bit, where one is; the commands it starts from are left as they were."""
    lim = robot.limits
    rng = np.random.default_rng(3)
    c = Commands(robot.home, lim, H)
    c.v, c.a = 0.3 * lim.v_max, -0.2 * lim.a_max
    for scale, exact in ((0.5, False), (40.0, True)):  # gentle jerks; jerks that hit the limits
        U = scale * lim.j_max * rng.uniform(-1, 1, (100, robot.nq))
        before = (c.q.copy(), c.v.copy(), c.a.copy())
        ahead = c.ahead(U)
        stepped = c.copy()
        for u in U:
            stepped.step(u)
        for x, y in ((ahead.q, stepped.q), (ahead.v, stepped.v), (ahead.a, stepped.a)):
            if exact:
                np.testing.assert_array_equal(x, y)
            else:
                np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)
        assert stepped.limited_steps > 0 if exact else stepped.limited_steps == 0
        assert all(np.array_equal(b, n) for b, n in zip(before, (c.q, c.v, c.a)))
