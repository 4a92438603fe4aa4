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


def test_nis_gate_drops_an_outlier():
    """A 0.5 m glitch in one measurement: without the gate the estimate jumps toward it; with
    the authors' gate (14.156) it is dropped and the estimate stays on the true flight."""
    r0, v0 = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 3.0])
    t = np.arange(0, 0.3, 0.01)
    truth = ballistic(r0, v0, t)
    out = {}
    for gate in (None, 14.156):
        est = BallEstimator(sigma=0.005, nis_gate=gate)
        for k, (ti, r) in enumerate(zip(t, truth)):
            est.update(ti, r + (np.array([0.5, 0.0, 0.0]) if k == 20 else 0.0))
        out[gate] = (np.linalg.norm(est.r - truth[-1]), est.rejected)
    assert out[14.156][1] == 1 and out[14.156][0] < 1e-3
    assert out[None][1] == 0 and out[None][0] > 10 * out[14.156][0]


def test_gravity_only_in_flight():
    """With gravity_above, a ball held still at 0.5 m is estimated still (no free fall in the
    model); once a measurement is above the height, the model falls with gravity."""
    est = BallEstimator(sigma=0.001, gravity_above=0.8)
    for ti in np.arange(0, 0.5, 0.01):
        est.update(ti, np.array([0.0, 0.0, 0.5]))
    assert not est.in_flight and abs(est.v[2]) < 1e-3
    always = BallEstimator(sigma=0.001)
    for ti in np.arange(0, 0.5, 0.01):
        always.update(ti, np.array([0.0, 0.0, 0.5]))
    assert abs(always.v[2]) > 0.05  # a model that always falls misreads a held ball's velocity
    # and so mispredicts where it will be: the MPC would dodge a ball that is not coming
    ahead = {}
    for name, e in (("gated", est), ("always", always)):
        e.predict(0.8)
        ahead[name] = abs(e.r[2] - 0.5)
    assert ahead["gated"] < 0.01 and ahead["always"] > 0.1
    est = BallEstimator(sigma=0.001, gravity_above=0.8)
    est.update(0.0, np.array([0.0, 0.0, 0.5]))
    est.update(0.5, np.array([0.0, 0.0, 0.85]))
    assert est.in_flight


def test_per_step_process_model():
    """The authors' form: one prediction step of h adds h² q to every variance."""
    est = BallEstimator(sigma=0.01, q=1000.0, process_model="per_step")
    est.update(0.0, np.zeros(3))
    P0 = est.P.copy()
    est.predict(0.01)
    F = np.block([[np.eye(3), 0.01 * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
    np.testing.assert_allclose(est.P, F @ P0 @ F.T + 1000.0 * 1e-4 * np.eye(6), atol=1e-12)


def test_authors_filter_needs_its_velocity_measurement():
    """With the authors' process noise (h² · 1000 on position and velocity per step) a
    position-only filter hardly learns the velocity from a noiseless throw; with their velocity
    measurement (differenced positions) it does."""
    r0, v0 = np.array([2.5, 1.0, 1.0]), np.array([-3.3, 0.0, 3.0])
    t = np.arange(0, 0.3, 0.01)
    errs = {}
    for measure_velocity in (False, True):
        est = BallEstimator(sigma=0.01, q=1000.0, process_model="per_step", gravity_above=0.8,
                            measure_velocity=measure_velocity)
        for ti in t:
            est.update(ti, ballistic(r0, v0, [ti])[0])
        errs[measure_velocity] = np.linalg.norm(est.v - (v0 + np.array([0, 0, -9.81]) * t[-1]))
    assert errs[False] > 0.3 and errs[True] < 0.1


def test_a_rejected_outlier_never_switches_gravity():
    """A ball falling at 0.6 m with the authors' gravity switch: one glitch reading 0.1 m is
    dropped by the gate and must not turn gravity off for the rest of the fall."""
    r0, v0 = np.array([0.0, 0.0, 1.5]), np.array([1.0, 0.0, 0.0])
    est = BallEstimator(sigma=0.001, gravity_above=0.8, nis_gate=14.156)
    t = np.arange(0, 0.45, 0.01)
    truth = ballistic(r0, v0, t)
    for k, (ti, r) in enumerate(zip(t, truth)):
        glitch = np.array([0.0, 0.0, 0.1 - r[2]]) if k == 40 else 0.0
        est.update(ti, r + glitch)
    assert est.rejected == 1 and est.in_flight
    np.testing.assert_allclose(est.v, v0 + np.array([0, 0, -9.81]) * t[-1], atol=0.05)
