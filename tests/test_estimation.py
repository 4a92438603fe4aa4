"""The ball's Kalman filter on a simulated throw."""

import numpy as np

from upright_cli.estimation import BallEstimator
from upright_cli.obstacles import ballistic


def test_estimate_converges_on_a_noisy_throw():
    rng = np.random.default_rng(4)
    r0, v0 = np.array([2.5, 0.0, 1.0]), np.array([-3.3, 0.1, 3.0])
    t = np.arange(0, 0.6, 0.01)  # 100 Hz motion capture
    truth = ballistic(r0, v0, t)
    sigma = 0.005
    est = BallEstimator(sigma=sigma)
    v_err, r_err, trace = [], [], []
    for ti, r in zip(t, truth):
        est.update(ti, r + sigma * rng.standard_normal(3))
        v_true = v0 + np.array([0, 0, -9.81]) * ti
        v_err.append(np.linalg.norm(est.v - v_true))
        r_err.append(np.linalg.norm(est.r - r))
        trace.append(np.trace(est.P[3:, 3:]))
    assert v_err[0] > 3.0  # the first measurement says nothing about the velocity
    # after 0.2 s: velocity within 0.2 m/s, position within 3 sigma (the noise is 5 mm per axis)
    assert max(v_err[20:]) < 0.2 and max(r_err[20:]) < 3 * sigma
    assert trace[-1] < 1e-3 * trace[0]
    # the prediction the MPC uses, 0.4 s ahead of the last update: within 4 cm (a velocity
    # error of a few cm/s times 0.4 s) and within three of the filter's own standard deviations
    est.predict(t[-1] + 0.4)
    err = np.linalg.norm(est.r - ballistic(r0, v0, [t[-1] + 0.4])[0])
    assert err < 0.04 and err <= 3 * np.sqrt(np.linalg.eigvalsh(est.P[:3, :3]).max())


def test_exact_measurements_recover_the_state():
    r0, v0 = np.array([0.0, 0.0, 1.0]), np.array([1.0, 2.0, 3.0])
    est = BallEstimator(sigma=1e-4, q=1e-6)
    for ti in np.arange(0, 0.3, 0.01):
        est.update(ti, ballistic(r0, v0, [ti])[0])
    np.testing.assert_allclose(est.v, v0 + np.array([0, 0, -9.81]) * est.t, atol=1e-3)
