"""Where a task's reference is at a time: the timing law and shapes of tray paths, and the
interpolation of joint-space paths (docs/design.md §Tasks). Offsets from the tray's start [m],
times from the run's start [s]; every function takes arrays of times.

Timing law of a tray path of nominal duration T_n (laps × period, or length / speed): the
path's progress s(t) [s of nominal time] runs at rate σ(t) ∈ [0, 1], rising from rest as the
smoothstep 3x² − 2x³ over the ramp τ = min(ramp, T_n), 1 in between, falling likewise at the
end; the path takes T_n + τ and its cruise speed is the nominal one. Both ends of the path are
at rest, so its reference has no velocity step (a circle's reference otherwise starts at full
speed, and the tray lags behind it from the first instant).

A path is any of :mod:`upright_cli.tasks.files`' shapes, told apart by its ``shape``.
"""

from __future__ import annotations

import math

import numpy as np



def _ramp_integral(x: np.ndarray) -> np.ndarray:
    """∫_0^x (3u² − 2u³) du = x³ − x⁴/2 for x in [0, 1]."""
    return x**3 - x**4 / 2


def progress(t, T_n: float, ramp: float) -> np.ndarray:
    """The fraction (…,) of a path done at times t (…,) [s]: s(t)/T_n of the timing law above."""
    t = np.asarray(t, float)
    tau = min(ramp, T_n)
    T = T_n + tau
    if tau == 0:
        return np.clip(t / T_n, 0.0, 1.0)
    s = np.where(t < tau, tau * _ramp_integral(np.clip(t, 0, tau) / tau),
                 np.where(t < T - tau, tau / 2 + (t - tau), T_n - tau * _ramp_integral(np.clip(T - t, 0, tau) / tau)))
    return np.clip(np.where(t >= T, T_n, s) / T_n, 0.0, 1.0)


def _polyline(path) -> tuple[np.ndarray, np.ndarray]:
    """The polyline's vertices (n+1, 3), the start first, and their arc lengths (n+1,) [m]."""
    P = np.vstack([np.zeros(3), np.asarray(path.points, float)])
    return P, np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]


def nominal_duration(path) -> float:
    """T_n [s]: laps × period, or the polyline's length over its speed."""
    if path.shape == "polyline":
        return float(_polyline(path)[1][-1] / path.speed)
    return float(path.laps * path.period)


def nominal_speed(path) -> float:
    """The path's cruise speed [m/s] (a line's peak: its cosine's)."""
    if path.shape == "circle":
        return 2 * math.pi * path.radius / path.period
    if path.shape == "line":
        return math.pi * float(np.linalg.norm(path.to)) / path.period
    return float(path.speed)


def path_length(path) -> float:
    """The length [m] the tray travels along the whole path."""
    if path.shape == "polyline":
        return float(_polyline(path)[1][-1])
    if path.shape == "circle":
        return 2 * math.pi * path.radius * path.laps
    return 2 * float(np.linalg.norm(path.to)) * path.laps


def offsets(path, fraction: np.ndarray) -> np.ndarray:
    """The tray's offsets (…, 3) [m] from its start at path fractions (…,) in [0, 1]."""
    p = np.asarray(fraction, float)
    if path.shape == "circle":
        h = math.radians(path.heading_deg)
        c = path.radius * np.array([math.cos(h), math.sin(h), 0.0])
        phi = h + math.pi + (1 if path.direction == "ccw" else -1) * 2 * math.pi * path.laps * p
        return c + path.radius * np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=-1)
    if path.shape == "line":
        return np.asarray(path.to, float) * ((1 - np.cos(2 * math.pi * path.laps * p)) / 2)[..., None]
    P, s = _polyline(path)
    at = p * s[-1]
    return np.stack([np.interp(at, s, P[:, i]) for i in range(3)], axis=-1)


class JointTrajectory:
    """q_d(t), v_d(t), a_d(t) of a joint path sampled at times t (n,) [s] with positions q (n, nq) and
    velocities v (n, nq) or None: cubic Hermite between samples when v is given, linear (its
    slope the velocity) when not; before the first sample its first point at rest, after the
    last its last point at rest."""

    def __init__(self, t: np.ndarray, q: np.ndarray, v: np.ndarray | None):
        self.t, self.q, self.v = np.asarray(t, float), np.asarray(q, float), None if v is None else np.asarray(v, float)

    @property
    def end(self) -> float:
        return float(self.t[-1])

    def __call__(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, v_d, a_d), each (K, nq), at times (K,) [s] (a_d zero for a linear path)."""
        tt = np.asarray(times, float)
        t, q = self.t, self.q
        i = np.clip(np.searchsorted(t, tt, side="right") - 1, 0, len(t) - 2)
        h = (t[i + 1] - t[i])[:, None]
        s = np.clip((tt[:, None] - t[i][:, None]) / h, 0.0, 1.0)
        q0, q1 = q[i], q[i + 1]
        if self.v is None:
            qd, vd, ad = q0 + s * (q1 - q0), (q1 - q0) / h, np.zeros_like(q0)
        else:
            v0, v1 = self.v[i] * h, self.v[i + 1] * h
            s2, s3 = s * s, s * s * s
            qd = (2 * s3 - 3 * s2 + 1) * q0 + (s3 - 2 * s2 + s) * v0 + (3 * s2 - 2 * s3) * q1 + (s3 - s2) * v1
            vd = ((6 * s2 - 6 * s) * (q0 - q1) + (3 * s2 - 4 * s + 1) * v0 + (3 * s2 - 2 * s) * v1) / h
            ad = ((12 * s - 6) * (q0 - q1) + (6 * s - 4) * v0 + (6 * s - 2) * v1) / (h * h)
        outside = ((tt < t[0]) | (tt >= t[-1]))[:, None]
        return qd, np.where(outside, 0.0, vd), np.where(outside, 0.0, ad)
