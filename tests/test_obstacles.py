"""Obstacle prediction: the projectile model against the closed form and against PyBullet."""

import numpy as np

from upright_cli.obstacles import FAR, Obstacle, Projectile, SuddenObstacle, ballistic


def test_ballistic_matches_the_closed_form():
    r0, v0 = np.array([1.0, -2.0, 0.5]), np.array([-3.0, 1.0, 4.0])
    tau = np.linspace(0, 1.2, 13)
    expected = np.column_stack([1 - 3 * tau, -2 + tau, 0.5 + 4 * tau - 4.905 * tau**2])
    np.testing.assert_allclose(ballistic(r0, v0, tau), expected, atol=1e-12)


def test_ballistic_matches_a_pybullet_ball_in_free_flight():
    """Independent physics: a sphere thrown in PyBullet (no drag) follows the same path."""
    from upright_cli._quiet import import_pybullet

    p = import_pybullet()
    cid = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        p.setTimeStep(1e-3, physicsClientId=cid)
        col = p.createCollisionShape(p.GEOM_SPHERE, radius=0.1, physicsClientId=cid)
        r0, v0 = np.array([0.0, 0.0, 2.0]), np.array([2.0, -1.0, 3.0])
        b = p.createMultiBody(0.27, col, basePosition=r0.tolist(), physicsClientId=cid)
        p.changeDynamics(b, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        p.resetBaseVelocity(b, v0.tolist(), [0, 0, 0], physicsClientId=cid)
        got = []
        for _ in range(600):
            p.stepSimulation(physicsClientId=cid)
            got.append(p.getBasePositionAndOrientation(b, physicsClientId=cid)[0])
    finally:
        p.disconnect(physicsClientId=cid)
    tau = np.arange(1, 601) * 1e-3
    # semi-implicit Euler is O(h) off the exact parabola: g h t / 2 ≈ 3 mm after 0.6 s
    np.testing.assert_allclose(np.array(got), ballistic(r0, v0, tau), atol=4e-3)


def test_projectile_prediction_from_an_earlier_estimate():
    ball = Projectile("ball", 0.1)
    tau = np.arange(3) * 0.1
    np.testing.assert_allclose(ball.predict(1.0, tau), np.broadcast_to(FAR, (3, 3)))  # not seen yet
    r, v = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 2.0])
    ball.estimate = (0.9, r, v)
    np.testing.assert_allclose(ball.predict(1.0, tau), ballistic(r, v, tau + 0.1))


def test_sudden_obstacle_is_known_only_after_it_jumps():
    o = SuddenObstacle("box", 0.2, None, np.array([1.0, 2.0, 3.0]), at=0.5)
    tau = np.arange(4) * 0.1
    assert o.position(0.4) is None
    np.testing.assert_allclose(o.predict(0.4, tau), np.broadcast_to(FAR, (4, 3)))  # no foresight
    np.testing.assert_allclose(o.predict(0.5, tau), np.broadcast_to([1, 2, 3], (4, 3)))
    static = Obstacle("s", np.array([0.0, 1.0, 0.0]), 0.3)
    np.testing.assert_allclose(static.predict(7.0, tau), np.broadcast_to([0, 1, 0], (4, 3)))


def test_nearest_point_of_a_flight():
    """Against a dense sampling of the parabola: the nearest point within 1e-9 m of the true
    distance, and the end of the flight (height 0.2 on the way down) found in closed form."""
    from upright_cli.obstacles import FORGET_BELOW, nearest_on_flight, time_to_height

    r, v = np.array([2.5, 1.0, 0.7]), np.array([-3.3, 0.2, 3.7])
    t_end = time_to_height(r, v, FORGET_BELOW)
    np.testing.assert_allclose(ballistic(r, v, [t_end])[0, 2], FORGET_BELOW, atol=1e-12)
    assert ballistic(r, v, [t_end + 1e-3])[0, 2] < FORGET_BELOW < ballistic(r, v, [t_end - 1e-3])[0, 2]
    rng = np.random.default_rng(3)
    p = rng.normal(size=(4, 5, 3)) * 0.8 + [0.5, 1.0, 1.0]
    near = nearest_on_flight(r, v, p, t_end)
    dense = ballistic(r, v, np.linspace(0, t_end, 400_001))
    d_true = np.linalg.norm(p[..., None, :] - dense, axis=-1).min(axis=-1)
    np.testing.assert_allclose(np.linalg.norm(near - p, axis=-1), d_true, atol=1e-9)


def test_path_projectile_rows_and_their_gradient():
    """Path mode: only the named spheres see the ball; the distance to the flight has the
    gradient of the distance to a fixed point at the nearest point (envelope theorem), checked
    by central differences."""
    ball = Projectile("ball", 0.1, mode="path")
    tau = np.arange(3) * 0.1
    r_s = np.array([[[0.5, 0.0, 1.0], [0.0, 0.5, 1.2]]] * 3)
    names = ["objects", "shoulder"]
    np.testing.assert_allclose(ball.nearest(0.0, tau, r_s, names), np.broadcast_to(FAR, r_s.shape))  # unseen
    r, v = np.array([2.0, 0.0, 1.0]), np.array([-3.0, 0.0, 3.0])
    ball.estimate = (0.0, r, v)
    near = ball.nearest(0.05, tau, r_s, names)
    np.testing.assert_allclose(near[:, 1], np.broadcast_to(FAR, (3, 3)))  # the shoulder is not constrained
    p = r_s[0, 0]
    dist = lambda x: np.linalg.norm(x - ball.nearest(0.05, tau[:1], x[None, None], ["objects"])[0, 0])  # noqa: E731
    n = (p - near[0, 0]) / np.linalg.norm(p - near[0, 0])
    h = 1e-6
    fd = np.array([(dist(p + h * e) - dist(p - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(fd, n, atol=1e-6)
    # the flight is followed from the time of the update, not from the estimate's time
    st = ball.state(0.05)
    np.testing.assert_allclose(st[0], ballistic(r, v, [0.05])[0], atol=1e-12)
